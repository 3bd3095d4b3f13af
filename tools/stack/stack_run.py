"""``awe-sitl run`` across processes: start sim, firmware, winch and supervisor with the run
folder's params.toml, show progress, stop them all when the mission ends, on Ctrl-C or when one
dies, then merge the logs (log.csv, and the run log log.parquet). The summary is the supervisor's,
marked incomplete if the run was not.

Injected crashes (faults.kill_winch_time, faults.kill_supervisor_time): the launcher is told that
the component's SIGKILL is a fault, restarts it after faults.restart_*_after wall seconds (with its
kill turned off) if asked, and says so on stderr and in the summary's ``faults``; such a run is
marked incomplete. Without the supervisor, the run ends when the flight software exits after its
failsafe landing.

A component still running when the launcher's grace ends is killed and named in the summary's
``killed_at_stop`` (and on stderr); its log ends with its threads' stacks.
"""

from __future__ import annotations

import json
import secrets
import sys
import time
from pathlib import Path
from typing import Any

from awe_core.params import Params, load_params
from tools.run_folder import write_json
from tools.stack.launcher import Component, Launcher, LaunchResult, tail_of_log

COMPONENTS = ("sim", "firmware", "winch", "supervisor")
#: The components' environment. OpenBLAS on one thread: with its default (a thread per core) the
#: flight software's main thread spun in exec_blas_async_wait for its worker, a tenth of the
#: samples of a lockstep run (perf); the flight is byte-identical either way.
COMPONENT_ENV = {"OPENBLAS_NUM_THREADS": "1"}


def component_argv(
    name: str,
    out: Path,
    instance: int,
    realtime: bool,
    speed: float,
    mission_args: list[str],
    key_prefix: str,
) -> list[str]:
    argv = [sys.executable, "-m", "tools.cli", name, "--config", str(out / "params.toml")]
    argv += ["--instance", str(instance), "--out", str(out)]
    argv += ["--set", f"stack.key_prefix={key_prefix}"]
    if realtime:
        argv += ["--realtime", "--speed", repr(speed)]
    if name == "supervisor":
        argv += mission_args
    return argv


#: The components that can be killed by a fault: name -> (kill time, restart delay) fields.
KILLABLE = {
    "winch": ("kill_winch_time", "restart_winch_after"),
    "supervisor": ("kill_supervisor_time", "restart_supervisor_after"),
}


def make_component(name: str, argv: list[str], params: Params) -> Component:
    """The launcher's view of a component, with its injected kill and restart (params.faults)."""
    role = "main" if name == "supervisor" else "service"
    if name not in KILLABLE or getattr(params.faults, KILLABLE[name][0]) < 0:
        return Component(name, argv, role=role, dumps_stack=True)
    kill, restart = KILLABLE[name]
    delay = getattr(params.faults, restart)
    return Component(
        name,
        argv,
        role=role,
        injected_kill=True,
        restart_after=delay if delay >= 0 else None,
        restart_argv=[*argv, "--set", f"faults.{kill}=-1"],  # the restart does not crash again
        dumps_stack=True,
    )


def _last_line(path: Path) -> str:
    return tail_of_log(path, 1) if path.exists() else ""


class Progress:
    """A live line on stderr (wall time and the supervisor's last progress line); also notes when
    the simulation started (the components' start-up time)."""

    def __init__(self, logs: Path, enabled: bool) -> None:
        self.log = logs / "supervisor.log"
        self.sim_log = logs / "sim.log"
        self.enabled = enabled
        self.startup: float | None = None
        self._next = 0.0
        self._tty = sys.stderr.isatty()
        self._last = ""

    def __call__(self, elapsed: float) -> None:
        if (
            self.startup is None
            and self.sim_log.exists()
            and "simulating" in self.sim_log.read_text(errors="replace")
        ):
            self.startup = elapsed
        if not self.enabled or elapsed < self._next:
            return
        self._next = elapsed + 0.5
        last = _last_line(self.log) or _last_line(self.sim_log)  # the sim's before the flight
        if self._tty:  # one live line
            print(f"\r\033[Kawe-sitl: {elapsed:6.1f} s wall | {last[:90]}", end="", file=sys.stderr)
        elif last != self._last:  # a log: one line per change
            print(f"awe-sitl: {elapsed:6.1f} s wall | {last}", file=sys.stderr)
        self._last = last

    def end(self) -> None:
        if self.enabled and self._tty:
            print(file=sys.stderr)


def run_stack(
    out: Path,
    mission_args: list[str],
    instance: int = 0,
    realtime: bool = False,
    speed: float = 1.0,
    progress: bool = True,
) -> tuple[dict[str, Any], LaunchResult]:
    """Fly the mission across the four processes; returns (summary, how the launch ended)."""
    logs = out / "logs"
    # this run's own Zenoh keys: a stack started on a taken instance cannot read another's records
    params = load_params(out / "params.toml")
    prefix = f"{params.stack.key_prefix}/run-{secrets.token_hex(4)}"
    components = [
        make_component(
            name, component_argv(name, out, instance, realtime, speed, mission_args, prefix), params
        )
        for name in COMPONENTS
    ]
    show = Progress(logs, progress)

    def on_fault(text: str) -> None:
        if progress:
            print(("\n" if sys.stderr.isatty() else "") + f"awe-sitl: {text}", file=sys.stderr)

    start = time.monotonic()
    with Launcher(components, logs, env=COMPONENT_ENV) as launcher:
        result = launcher.wait(on_poll=show, on_fault=on_fault)
    show.end()
    wall = time.monotonic() - start
    # after the flight: the run log's readers import the whole flight (its column names), which
    # the components need the cores for at start-up
    from tools.run_log import finish_run_logs, recovered_summary

    path = out / "summary.json"
    # a supervisor killed before it wrote the summary: what its mission log tells
    summary: dict[str, Any] = (
        json.loads(path.read_text()) if path.exists() else recovered_summary(out)
    )
    if not result.ok:
        summary["completed"] = False
        summary["failure"] = result.reason
        summary["incomplete"] = True
    if result.faults:  # a component was killed: its logs end there
        summary["faults"] = list(result.faults)
        summary["incomplete"] = True
    summary["wall_time_s"] = wall
    summary["startup_wall_time_s"] = show.startup
    summary["components_exit"] = result.returncodes
    if result.killed_at_stop:  # hung at the end: its log ends in its threads' stacks
        summary["killed_at_stop"] = list(result.killed_at_stop)
        for name in result.killed_at_stop:
            on_fault(f"{name} did not stop in time and was killed; see {launcher.log_path(name)}")
    write_json(path, summary)
    finish_run_logs(out)
    return summary, result
