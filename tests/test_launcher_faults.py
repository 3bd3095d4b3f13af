"""The launcher and injected crashes (faults.kill_*_time): a component that kills itself by the
fault plan is not the run's failure; it is restarted or the run goes on without it, and without
its main component the run ends when a service exits 0. Tiny Python components, as in
tests/test_launcher.py (whose fixture stops every launcher even when a test fails)."""

from __future__ import annotations

import os
import signal
import time

from tests.test_launcher import SERVICE, STOP_LIMIT_S, alive, make_launcher, py, wait_for
from tools.stack.launcher import Component

__all__ = ["make_launcher"]  # the fixture, used by name

SUICIDE = "import os, signal, time; time.sleep(0.2); os.kill(os.getpid(), signal.SIGKILL)"


def test_injected_kill_of_a_service_is_a_fault_and_the_run_goes_on(make_launcher):
    launcher = make_launcher(
        Component("winch", py(SUICIDE), injected_kill=True),
        Component("sim", py(SERVICE)),
        Component("supervisor", py("import time; time.sleep(0.6)"), role="main"),
    )
    launcher.start()
    pids = launcher.pids
    said: list[str] = []
    result = launcher.wait(on_fault=said.append)
    assert result.ok, result.reason
    assert result.reason == "supervisor finished"
    assert len(result.faults) == 1 and said == list(result.faults)
    assert result.faults[0].startswith("winch killed (injected fault) at ")
    assert result.returncodes == {"winch": -9, "sim": -15, "supervisor": 0}
    assert not any(alive(pid) for pid in pids.values())


def test_injected_kill_with_restart_starts_it_again_with_its_restart_argv(make_launcher):
    restarted = "print('second life', flush=True)\nimport time\nwhile True: time.sleep(0.02)"
    launcher = make_launcher(
        Component(
            "winch", py(SUICIDE), injected_kill=True, restart_after=0.2, restart_argv=py(restarted)
        ),
        Component("supervisor", py("import time; time.sleep(1.5)"), role="main"),
    )
    launcher.start()
    first = launcher.pids["winch"]
    result = launcher.wait()
    assert result.ok, result.reason
    assert [f.split(" at ")[0] for f in result.faults] == [
        "winch killed (injected fault)",
        "winch restarted",
    ]
    assert "restart in 0.2 s" in result.faults[0]
    second = launcher.pids["winch"]
    assert second != first and not alive(second)
    log = launcher.log_path("winch").read_text()
    assert "--- launcher: winch restarted ---\nsecond life\n" in log
    assert result.returncodes["winch"] == -15  # the restarted one was stopped at the end


def test_main_killed_by_its_fault_ends_the_run_when_a_service_exits_0(make_launcher):
    firmware = "import time; time.sleep(0.6); print('landed, disarmed')"
    launcher = make_launcher(
        Component("sim", py(SERVICE)),
        Component("firmware", py(firmware)),
        Component("supervisor", py(SUICIDE), role="main", injected_kill=True),
    )
    launcher.start()
    pids = launcher.pids
    result = launcher.wait()
    assert not result.ok and not result.interrupted and result.failed_component is None
    assert result.reason == "supervisor lost (injected fault); firmware ended the run"
    assert result.faults[0].endswith("; the run goes on without it")
    assert result.returncodes == {"sim": -15, "firmware": 0, "supervisor": -9}
    assert not any(alive(pid) for pid in pids.values())


def test_only_one_kill_is_a_fault_a_second_one_fails_the_run_within_2_s(make_launcher):
    # the restart is the same program, so it is killed again: that death is a failure
    launcher = make_launcher(
        Component("winch", py(SUICIDE), injected_kill=True, restart_after=0.0),
        Component("sim", py(SERVICE)),
        Component("supervisor", py("import time; time.sleep(60)"), role="main"),
    )
    launcher.start()
    died_at: list[float] = []

    def watch(_elapsed: float) -> None:
        if not died_at and "winch restarted" in " ".join(faults):
            died_at.append(time.monotonic())

    faults: list[str] = []
    result = launcher.wait(on_poll=watch, on_fault=faults.append)
    assert time.monotonic() - died_at[0] < 0.2 + STOP_LIMIT_S
    assert not result.ok and result.failed_component == "winch"
    assert result.reason.startswith("winch died (exit -9, SIGKILL)")
    assert len(result.faults) == 2


def test_a_service_killed_by_someone_else_is_still_a_failure(make_launcher):
    launcher = make_launcher(
        Component("sim", py(SERVICE)),  # no injected kill: any death fails the run
        Component("supervisor", py("import time; time.sleep(60)"), role="main"),
    )
    launcher.start()
    wait_for(lambda: alive(launcher.pids["sim"]))
    os.kill(launcher.pids["sim"], signal.SIGKILL)
    result = launcher.wait()
    assert not result.ok and result.failed_component == "sim" and result.faults == ()
