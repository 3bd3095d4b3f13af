"""Pytest plugin: fail the session when tests leave processes running, and kill those processes.

Enabled from tests/conftest.py with ``pytest_plugins = ["process_guard"]``. At session end it
looks (Linux /proc, no dependencies) for live processes that are

- descendants of the pytest process (parent-pid chain),
- carrying this session's marker variable in their environment (every child inherits it from
  ``os.environ``, so this also finds orphans re-parented to init and daemons in their own session),
- members of a process group or session given to :func:`track` (the launcher's children are
  tracked through ``tools.stack.launcher.SPAWN_HOOKS``),

other than those that already existed at session start. Each is killed with SIGKILL by pid (a pidfd
where available, after re-checking its start time, so a recycled pid is never hit), listed, and
the session's exit status is set to "tests failed".
"""

from __future__ import annotations

import contextlib
import os
import secrets
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

MARKER_VAR = "AWE_SITL_TEST_SESSION"
_marker = ""
_preexisting: set[tuple[int, int]] = set()  # (pid, start time)
_tracked: dict[int, int] = {}  # group/session leader pid -> its start time (clock ticks)


def _stat(pid: int) -> tuple[str, int, int, int, int] | None:
    """(state, ppid, pgid, sid, start time) of ``pid`` from /proc, None if it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()  # after "pid (comm) ": comm may hold anything
    return fields[0], int(fields[1]), int(fields[2]), int(fields[3]), int(fields[19])


def _table() -> dict[int, tuple[str, int, int, int, int]]:
    table = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (st := _stat(int(entry))) is not None:
            table[int(entry)] = st
    return table


def _has_marker(pid: int) -> bool:
    try:
        environ = Path(f"/proc/{pid}/environ").read_bytes()
    except OSError:
        return False
    return f"{MARKER_VAR}={_marker}".encode() in environ.split(b"\0")


def track(proc: subprocess.Popen[bytes] | int) -> None:
    """Sweep ``proc`` (a Popen or pid) and its process group / session at session end."""
    pid = proc if isinstance(proc, int) else proc.pid
    if (st := _stat(pid)) is not None:
        _tracked[pid] = st[4]


def _ours(table: dict[int, tuple[str, int, int, int, int]]) -> set[int]:
    me = os.getpid()
    found, frontier = set(), [me]
    while frontier:  # the parent-pid chain down from pytest
        parent = frontier.pop()
        children = [pid for pid, st in table.items() if st[1] == parent and pid not in found]
        found.update(children)
        frontier.extend(children)

    def tracked(leader: int) -> bool:  # a group id is ours unless its pid was recycled
        return leader in _tracked and (leader not in table or table[leader][4] == _tracked[leader])

    found |= {pid for pid, st in table.items() if tracked(pid) or tracked(st[2]) or tracked(st[3])}
    found |= {pid for pid in table if _has_marker(pid)}
    return {
        pid
        for pid in found - {me}
        if table[pid][0] not in "ZX" and (pid, table[pid][4]) not in _preexisting
    }


def _kill(pid: int, start_time: int) -> None:
    fd = None
    with contextlib.suppress(OSError):
        fd = os.pidfd_open(pid) if hasattr(os, "pidfd_open") else None
    try:
        st = _stat(pid)
        if st is not None and st[4] == start_time:
            with contextlib.suppress(OSError):
                if fd is not None:
                    signal.pidfd_send_signal(fd, signal.SIGKILL)
                else:
                    os.kill(pid, signal.SIGKILL)
    finally:
        if fd is not None:
            os.close(fd)


def _xdist_controller(config: pytest.Config) -> bool:
    """The pytest-xdist process that only hands tests to its workers: each worker guards its own
    tests (and the controller would take its live workers, which carry its marker, for leaks)."""
    return bool(getattr(config.option, "numprocesses", None)) and not hasattr(config, "workerinput")


def pytest_sessionstart(session: pytest.Session) -> None:
    global _marker
    if _xdist_controller(session.config):
        return
    _marker = f"{os.getpid()}-{secrets.token_hex(6)}"
    os.environ[MARKER_VAR] = _marker
    table = _table()
    _preexisting.update((pid, table[pid][4]) for pid in _ours(table))
    with contextlib.suppress(ImportError):
        from tools.stack import launcher

        launcher.SPAWN_HOOKS.append(track)


@pytest.hookimpl(tryfirst=True)
def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _xdist_controller(session.config):
        _report(session, _worker_leaks)
        return
    table = _table()
    leaked = sorted(_ours(table))
    if not leaked:
        return
    lines = []
    for pid in leaked:
        state, ppid, pgid, sid, start_time = table[pid]
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
        except OSError:
            cmd = "?"
        lines.append(f"pid {pid} (ppid {ppid}, pgid {pgid}, sid {sid}, {state}): {cmd[:200]}")
        _kill(pid, start_time)
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        for pid in leaked:  # reap our own children, so they do not linger as zombies
            with contextlib.suppress(ChildProcessError):
                os.waitpid(pid, os.WNOHANG)
        if all((st := _stat(pid)) is None or st[0] in "ZX" for pid in leaked):
            break
        time.sleep(0.02)
    workeroutput = getattr(session.config, "workeroutput", None)
    if workeroutput is not None:  # an xdist worker: its controller reports
        workeroutput["process_guard_leaks"] = lines
        return
    _report(session, lines)


_worker_leaks: list[str] = []


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node: object, error: object) -> None:
    """xdist controller: collect what a finished worker's guard found and killed."""
    _worker_leaks.extend(getattr(node, "workeroutput", {}).get("process_guard_leaks", []))


def _report(session: pytest.Session, lines: list[str]) -> None:
    """Print the leaked processes and fail the session (nothing to do when there are none)."""
    if not lines:
        return
    title = f"process_guard: {len(lines)} process(es) left running by the tests, now killed"
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is not None:
        reporter.write_line("")  # end the progress line
        reporter.write_sep("!", title, red=True)
        for line in lines:
            reporter.write_line(line, red=True)
    else:
        print(title, *lines, sep="\n", file=sys.stderr)
    if session.exitstatus in (pytest.ExitCode.OK, pytest.ExitCode.NO_TESTS_COLLECTED):
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
