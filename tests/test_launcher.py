"""Tests of the process launcher (tools/stack/launcher.py) and the port plan (tools/stack/ports.py),
with tiny Python components; every launcher is stopped by a fixture even when a test fails."""

from __future__ import annotations

import gc
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tools.stack import launcher as launcher_module
from tools.stack.launcher import Component, Launcher
from tools.stack.ports import DEFAULT_PORTS, Ports, find_free_instance, ports_for

STOP_LIMIT_S = 2.0  # the target: the others are stopped within 2 s

SERVICE = "import time\nwhile True: time.sleep(0.02)"
IGNORES_TERM = (
    "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
    "print('ready', flush=True); time.sleep(60)"
)
# A component whose child (same process group) ignores SIGTERM; prints the grandchild's pid.
WITH_GRANDCHILD = f"""
import subprocess, sys, time
child = subprocess.Popen([sys.executable, "-c", {IGNORES_TERM!r}])
print("grandchild", child.pid, flush=True)
time.sleep(60)
"""


def py(code: str) -> list[str]:
    return [sys.executable, "-c", code]


def alive(pid: int, start_time: int | None = None) -> bool:
    """Whether ``pid`` is a running process (a zombie counts as gone); with ``start_time`` (clock
    ticks after boot, /proc/PID/stat field 22), only if it is still that process: pids wrap at
    kernel.pid_max (32768 here), and a busy test session can hand a dead one's pid on within
    seconds."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    fields = stat[stat.rindex(")") + 2 :].split()
    return fields[0] not in "ZX" and (start_time is None or int(fields[19]) == start_time)


def wait_for(predicate: Callable[[], bool], timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, "timed out waiting for the components"
        time.sleep(0.01)


def grandchild_pid(log: Path) -> int:
    """Wait until the component has started its grandchild and the grandchild ignores SIGTERM."""
    wait_for(lambda: log.read_text().count("grandchild") == 1 and "ready" in log.read_text())
    return int(log.read_text().split("grandchild")[1].split()[0])


@pytest.fixture
def make_launcher(tmp_path: Path) -> Iterator[Callable[..., Launcher]]:
    made: list[Launcher] = []

    def make(*components: Component) -> Launcher:
        launcher = Launcher(components, tmp_path / "logs")
        made.append(launcher)
        return launcher

    try:
        yield make
    finally:
        for launcher in made:
            launcher.stop()


def test_main_exit_0_ends_the_run_and_stops_the_services(make_launcher):
    launcher = make_launcher(
        Component("sim", py(SERVICE)),
        Component("supervisor", py("import time; time.sleep(0.3); print('done')"), role="main"),
        Component("winch", py(SERVICE)),
    )
    launcher.start()
    pids = launcher.pids
    polls: list[float] = []
    result = launcher.wait(on_poll=polls.append)
    assert result.ok, result.reason
    assert result.reason == "supervisor finished"
    assert (result.failed_component, result.interrupted) == (None, False)
    assert result.returncodes == {"sim": -signal.SIGTERM, "supervisor": 0, "winch": -15}
    assert result.killed_at_stop == ()  # they all went at the SIGTERM
    assert not any(alive(pid) for pid in pids.values())
    assert polls and polls == sorted(polls) and polls[-1] >= 0.2
    assert (launcher.log_dir / "supervisor.log").read_text() == "done\n"


def test_killed_service_stops_the_others_within_2_s_and_is_named(make_launcher):
    launcher = make_launcher(
        Component("sim", py(SERVICE)),
        Component("firmware", py(SERVICE)),
        Component("winch", py(IGNORES_TERM)),
        Component("supervisor", py("import time; time.sleep(60)"), role="main"),
    )
    launcher.start()
    pids = launcher.pids
    wait_for(lambda: "ready" in launcher.log_path("winch").read_text())
    killed_at: list[float] = []

    def kill_firmware(elapsed_s: float) -> None:
        if elapsed_s > 0.2 and not killed_at:
            os.kill(pids["firmware"], signal.SIGKILL)
            killed_at.append(time.monotonic())

    result = launcher.wait(on_poll=kill_firmware)
    stop_s = time.monotonic() - killed_at[0]
    assert stop_s < STOP_LIMIT_S
    assert not result.ok and not result.interrupted
    assert result.failed_component == "firmware"
    assert result.reason == (
        f"firmware died (exit -9, SIGKILL); see {launcher.log_path('firmware')}"
    )
    assert result.returncodes["firmware"] == -9
    assert result.returncodes["winch"] == -9  # ignored SIGTERM: killed after the grace time
    assert result.returncodes["sim"] == result.returncodes["supervisor"] == -15
    assert not any(alive(pid) for pid in pids.values())


def test_main_exit_nonzero_fails_naming_main_with_its_log_tail(make_launcher):
    main = "import sys\nfor i in range(30): print('line', i)\nsys.exit(3)"
    launcher = make_launcher(
        Component("sim", py(SERVICE)), Component("supervisor", py(main), role="main")
    )
    launcher.start()
    result = launcher.wait()
    assert not result.ok and result.failed_component == "supervisor"
    assert result.reason.startswith("supervisor failed (exit 3); see ")
    assert "\n" not in result.reason
    assert result.log_tail.splitlines() == [f"line {i}" for i in range(10, 30)]
    assert result.returncodes == {"sim": -15, "supervisor": 3}


def test_service_exiting_cleanly_is_a_failure(make_launcher):
    launcher = make_launcher(
        Component("winch", py("pass")), Component("supervisor", py(SERVICE), role="main")
    )
    launcher.start()
    result = launcher.wait()
    assert (result.ok, result.failed_component) == (False, "winch")
    assert result.reason.startswith("winch died (exit 0)")


# A stack component that never runs its stop handler, as when its main thread is held inside a
# library call: SIGTERM is blocked before any thread starts (numpy's start with the mask), so it
# stays pending; prints "ready" once run_component has set up its handlers.
HELD_COMPONENT = """
import signal
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
import sys, time
from pathlib import Path
from awe_core.params import load_params
from tools.stack.component import ComponentContext, run_component

def held_in_a_library_call():
    print("ready", flush=True)
    time.sleep(60)

ctx = ComponentContext.make("held", load_params(), 0, Path(sys.argv[1]), False, 1.0)
sys.exit(run_component(ctx, held_in_a_library_call))
"""


def test_a_component_that_does_not_stop_writes_its_stack_before_the_kill(make_launcher, tmp_path):
    launcher = make_launcher(
        Component("held", [*py(HELD_COMPONENT), str(tmp_path)], dumps_stack=True)
    )
    launcher.start()
    log = launcher.log_path("held")
    wait_for(lambda: "ready" in log.read_text())
    launcher.stop()
    assert launcher.returncodes() == {"held": -9}
    assert launcher.killed_at_stop == ("held",)
    text = log.read_text()
    assert "most recent call first" in text  # faulthandler's header, one per thread
    assert "in held_in_a_library_call" in text  # where the main thread was held
    assert "stopped" not in text  # it never ran its stop handler


def test_a_service_that_outlives_the_end_of_a_good_run_is_named(
    make_launcher, monkeypatch, tmp_path
):
    monkeypatch.setattr(launcher_module, "END_GRACE_S", 0.3)  # the stop after a finished run
    stubborn_log = tmp_path / "logs" / "stubborn.log"
    ends_once_it_ignores = (
        "import pathlib, time\n"
        f"while 'ready' not in pathlib.Path({str(stubborn_log)!r}).read_text(): time.sleep(0.01)"
    )
    launcher = make_launcher(
        Component("stubborn", py(IGNORES_TERM)),
        Component("supervisor", py(ends_once_it_ignores), role="main"),
        Component("winch", py(SERVICE)),
    )
    launcher.start()
    result = launcher.wait()
    assert result.ok, result.reason  # the mission itself ended well
    assert result.killed_at_stop == ("stubborn",)
    assert result.returncodes == {"stubborn": -9, "supervisor": 0, "winch": -15}


def test_child_ignoring_sigterm_is_killed_within_2_s(make_launcher):
    launcher = make_launcher(Component("stubborn", py(IGNORES_TERM)))
    launcher.start()
    pid = launcher.pids["stubborn"]
    wait_for(lambda: "ready" in launcher.log_path("stubborn").read_text())
    t0 = time.monotonic()
    launcher.stop()
    stop_s = time.monotonic() - t0
    assert 1.0 <= stop_s < STOP_LIMIT_S  # the 1 s grace, then SIGKILL
    assert launcher.returncodes() == {"stubborn": -9}
    assert not alive(pid)
    t0 = time.monotonic()
    launcher.stop()  # idempotent, and immediate once everything is reaped
    assert time.monotonic() - t0 < 0.1


def test_grandchild_in_the_process_group_is_cleaned_up(make_launcher):
    launcher = make_launcher(Component("parent", py(WITH_GRANDCHILD)))
    launcher.start()
    grandchild = grandchild_pid(launcher.log_path("parent"))
    assert alive(grandchild)
    t0 = time.monotonic()
    launcher.stop()
    assert time.monotonic() - t0 < STOP_LIMIT_S
    assert launcher.returncodes() == {"parent": -15}
    wait_for(lambda: not alive(grandchild), timeout=1.0)


def test_grandchild_of_a_killed_component_is_cleaned_up(make_launcher):
    launcher = make_launcher(
        Component("parent", py(WITH_GRANDCHILD)), Component("main", py(SERVICE), role="main")
    )
    launcher.start()
    grandchild = grandchild_pid(launcher.log_path("parent"))
    os.kill(launcher.pids["parent"], signal.SIGKILL)  # the grandchild stays in the group
    result = launcher.wait()
    assert result.failed_component == "parent"
    wait_for(lambda: not alive(grandchild), timeout=1.0)


def test_context_manager_stops_on_exception(tmp_path):
    components = [Component("a", py(SERVICE)), Component("b", py(SERVICE))]
    with pytest.raises(RuntimeError, match="boom"), Launcher(components, tmp_path) as launcher:
        pids = launcher.pids
        raise RuntimeError("boom")
    assert not any(alive(pid) for pid in pids.values())


def test_unspawnable_component_stops_the_started_ones(tmp_path):
    launcher = Launcher(
        [Component("a", py(SERVICE)), Component("b", [str(tmp_path / "no-such-program")])],
        tmp_path,
    )
    with pytest.raises(FileNotFoundError):
        launcher.start()
    assert not alive(launcher.pids["a"])


def test_interrupt_and_sigterm_stop_everything(make_launcher):
    for cause, label in ((KeyboardInterrupt, "Ctrl-C"), (signal.SIGTERM, "SIGTERM")):
        launcher = make_launcher(Component("a", py(SERVICE)), Component("m", py(SERVICE), "main"))
        launcher.start()

        def interrupt(elapsed_s: float, cause=cause) -> None:
            if elapsed_s > 0.1:
                if cause is KeyboardInterrupt:
                    raise KeyboardInterrupt
                os.kill(os.getpid(), cause)

        before = signal.getsignal(signal.SIGTERM)
        result = launcher.wait(on_poll=interrupt)
        assert signal.getsignal(signal.SIGTERM) is before
        assert result.interrupted and not result.ok and result.failed_component is None
        assert result.reason == f"interrupted ({label}); all components stopped"
        assert not any(alive(pid) for pid in launcher.pids.values())


def test_collected_launcher_stops_its_processes(tmp_path):
    launcher = Launcher([Component("a", py(SERVICE))], tmp_path)
    launcher.start()
    pid = launcher.pids["a"]
    del launcher
    gc.collect()
    assert not alive(pid)


def test_components_are_validated(tmp_path):
    with pytest.raises(ValueError, match="role"):
        Component("a", py(SERVICE), role="daemon")
    with pytest.raises(ValueError, match="unique"):
        Launcher([Component("a", py(SERVICE)), Component("a", py(SERVICE))], tmp_path)
    with pytest.raises(ValueError, match="main"):
        Launcher([Component("a", ["x"], "main"), Component("b", ["x"], "main")], tmp_path)


def test_ports_for_offsets_every_port():
    assert ports_for(0) == DEFAULT_PORTS == Ports(4560, 14580, 7447, 14550, 14540)
    assert ports_for(7) == Ports(hil=4567, ground=14587, zenoh=7454, gcs=14557, api=14547)
    assert ports_for(2, base=Ports(1000, 2000, 3000, 4000, 5000)) == Ports(
        1002, 2002, 3002, 4002, 5002
    )


@pytest.mark.parametrize("instance", [-1, 100, 1.5, "3", True])
def test_ports_for_rejects_bad_instances(instance):
    with pytest.raises(ValueError, match=r"0\.\.99"):
        ports_for(instance)


def test_find_free_instance_returns_bindable_ports():
    instance = find_free_instance()
    assert 10 <= instance <= 99
    ports = ports_for(instance)
    for port in (ports.hil, ports.ground, ports.zenoh):
        for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
            with socket.socket(socket.AF_INET, kind) as sock:
                sock.bind(("127.0.0.1", port))
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", ports.zenoh))
        assert find_free_instance(instance) > instance


def test_xdist_workers_take_instances_that_can_never_hear_each_other(monkeypatch):
    """Worker K of 2 takes instances of parity K: two workers probing at once can neither pick the
    same instance nor two whose tool ports overlap (n and n + 10)."""
    from tools.stack.testing import free_instance

    monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", "2")
    picked = {}
    for k in (0, 1):
        monkeypatch.setenv("PYTEST_XDIST_WORKER", f"gw{k}")
        picked[k] = {free_instance() for _ in range(20)} | {
            free_instance(start) for start in (31, 40)
        }
        assert all(n % 2 == k for n in picked[k]), picked[k]
    assert all(abs(a - b) not in (0, 10) for a in picked[0] for b in picked[1])


def test_find_free_instance_skips_an_instance_whose_tool_ports_a_running_stack_sends_to():
    # a private port range, so that nothing else on the machine decides the answer
    base = Ports(hil=41000, ground=41200, zenoh=41400, gcs=41610, api=41600)
    first = find_free_instance(20, base)
    assert find_free_instance(first, base) == first
    neighbour = ports_for(first + 10, base)  # sends API telemetry to first's GCS port
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as running:
        running.bind(("127.0.0.1", neighbour.hil))
        chosen = find_free_instance(first, base)
    assert chosen != first and abs(chosen - (first + 10)) != 10


@pytest.mark.parametrize("workers", [[], ["-n", "2"]], ids=["serial", "xdist"])
def test_process_guard_kills_and_reports_leaks(tmp_path, workers):
    pid_file = tmp_path / "pids"
    (tmp_path / "test_leak.py").write_text(
        textwrap.dedent(f"""
        import subprocess, time
        def start_time(pid):
            stat = open(f"/proc/{{pid}}/stat").read()
            return stat[stat.rindex(")") + 2 :].split()[19]
        def test_leaks():
            child = subprocess.Popen(["sleep", "60"])
            orphan = subprocess.Popen(["sh", "-c", "setsid sleep 60 >/dev/null 2>&1 & echo $!"],
                                      stdout=subprocess.PIPE, text=True)
            pids = [child.pid, int(orphan.communicate()[0])]
            open({str(pid_file)!r}, "w").write(
                " ".join(f"{{pid}}:{{start_time(pid)}}" for pid in pids)
            )
        """)
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent)}
    argv = [sys.executable, "-m", "pytest", "-p", "process_guard", "-q", "-p", "no:cacheprovider"]
    run = subprocess.run(
        [*argv, *workers],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    started = [tuple(map(int, entry.split(":"))) for entry in pid_file.read_text().split()]
    pids = [pid for pid, _ in started]
    # what the guard says first: if it missed one, this names it rather than the wait below
    assert run.returncode == pytest.ExitCode.TESTS_FAILED, run.stdout + run.stderr
    assert "2 process(es) left running by the tests, now killed" in run.stdout, run.stdout
    assert all(f"pid {pid} " in run.stdout for pid in pids), run.stdout
    # the same processes gone (a pid handed on to a new process meanwhile is not one of them);
    # SIGKILL takes effect when the process next runs, which a loaded machine can delay (a
    # 2 s wait once ran out in a clean-clone CI run), so the wait allows 10 s
    deadline = time.monotonic() + 10.0
    while any(alive(pid, start) for pid, start in started):
        survivors = [pid for pid, start in started if alive(pid, start)]
        assert time.monotonic() < deadline, (
            f"still running 10 s after the guard's kill: {survivors}"
        )
        time.sleep(0.02)


# A launcher that hangs on Ctrl-C with a component in its own session (as the real one starts them).
HUNG_LAUNCHER = """
import signal, subprocess, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"],
                         start_new_session=True)
print(child.pid, flush=True)
time.sleep(60)
"""


def test_stop_launcher_kills_the_components_of_a_launcher_that_hangs():
    from tools.stack.testing import stop_launcher

    proc = subprocess.Popen(py(HUNG_LAUNCHER), stdout=subprocess.PIPE, text=True)
    try:
        component = int(proc.stdout.readline())
        assert alive(component)
        stop_launcher(proc, timeout=0.5)
        assert proc.returncode == -signal.SIGKILL  # it ignored Ctrl-C and was killed
        wait_for(lambda: not alive(component), timeout=2.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
