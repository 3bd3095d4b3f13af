"""``awe-sitl run`` across processes: start sim, firmware, winch and supervisor with the run
folder's params.toml, show progress, stop them all when the mission ends, on Ctrl-C or when one
dies, then merge the logs (log.csv, and the run log log.parquet). The summary is the supervisor's,
marked incomplete if the run was not.
"""

from __future__ import annotations

import json
import secrets
import sys
import time
from pathlib import Path
from typing import Any

from awe_core.params import load_params
from tools.run_folder import write_json
from tools.run_log import finish_run_logs, recovered_summary
from tools.stack.launcher import Component, Launcher, LaunchResult

COMPONENTS = ("sim", "firmware", "winch", "supervisor")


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
        last = ""
        if self.log.exists():
            lines = self.log.read_text(errors="replace").splitlines()
            last = lines[-1] if lines else ""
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
    prefix = f"{load_params(out / 'params.toml').stack.key_prefix}/run-{secrets.token_hex(4)}"
    components = [
        Component(
            name,
            component_argv(name, out, instance, realtime, speed, mission_args, prefix),
            role="main" if name == "supervisor" else "service",
        )
        for name in COMPONENTS
    ]
    show = Progress(logs, progress)
    start = time.monotonic()
    with Launcher(components, logs) as launcher:
        result = launcher.wait(on_poll=show)
    show.end()
    wall = time.monotonic() - start
    path = out / "summary.json"
    # a supervisor killed before it wrote the summary: what its mission log tells
    summary: dict[str, Any] = (
        json.loads(path.read_text()) if path.exists() else recovered_summary(out)
    )
    if not result.ok:
        summary["completed"] = False
        summary["failure"] = result.reason
        summary["incomplete"] = True
    summary["wall_time_s"] = wall
    summary["startup_wall_time_s"] = show.startup
    summary["components_exit"] = result.returncodes
    write_json(path, summary)
    finish_run_logs(out)
    return summary, result
