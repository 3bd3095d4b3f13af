"""Start the stack's components as child processes, watch them, and stop them all together.

Each component runs in its own session (so its own process group): Ctrl-C at the terminal reaches
only the launcher, which then stops every group itself, grandchildren included. Only processes we
started are signalled, by the process-group id of the child we spawned; a child's pid is reaped
only after its group has been killed, so that id cannot be recycled while we still signal it.
A grandchild that leaves its group (setsid, setpgid) escapes the launcher.

Injected crashes (faults.kill_*_time): a component marked ``injected_kill`` that dies by SIGKILL
once is a fault, not the run's failure. It is restarted after ``restart_after`` wall seconds (with
``restart_argv``), or the run goes on without it; when that was the main component, a service
that then exits 0 (the flight software after its failsafe landing) ends the run. Every such event
is in the result's ``faults``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
import weakref
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

ROLES = ("main", "service")
DEATH_GRACE_S = 1.0  # SIGTERM to SIGKILL when a component died
END_GRACE_S = 5.0  # SIGTERM to SIGKILL at the end of a run or on Ctrl-C (they exit in ~0.5 s)
REAP_TIMEOUT_S = 0.5  # after SIGKILL: longest wait for the kernel to reap a group leader
#: Sent to a ``dumps_stack`` component still running at the end of its grace, before the
#: SIGKILL: it writes every thread's Python stack to its log (tools/stack/component.py), so a hang
#: can be read afterwards.
STACK_DUMP_SIGNAL = signal.SIGUSR1
STACK_DUMP_WAIT_S = 0.2  # for the dump to be written (it is written from the signal handler)
LOG_TAIL_LINES = 20
# Called with every Popen right after it is spawned (tests/process_guard.py tracks its group).
SPAWN_HOOKS: list[Callable[[subprocess.Popen[bytes]], object]] = []


@dataclass(frozen=True)
class Component:
    """A process of the stack. ``role="main"``: its exit with status 0 ends the run (the
    supervisor); ``role="service"``: runs until stopped, any exit of its own is a failure."""

    name: str
    argv: list[str]
    role: str = "service"
    #: one death by SIGKILL is an injected fault (the component kills itself), not a failure
    injected_kill: bool = False
    #: wall seconds after such a death before it is started again (None: never)
    restart_after: float | None = None
    #: the restart's command line (None: argv), e.g. with its kill fault turned off
    restart_argv: list[str] | None = None
    #: it writes its stacks on STACK_DUMP_SIGNAL (any other process would die of that signal)
    dumps_stack: bool = False

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(
                f"component {self.name}: role must be one of {ROLES}, got {self.role!r}"
            )
        if not self.argv:
            raise ValueError(f"component {self.name}: empty argv")


@dataclass(frozen=True)
class LaunchResult:
    """How a run ended. ``returncodes``: name -> exit status after the stop (negative: killed by
    that signal; None: could not be reaped). ``log_tail``: last lines of the failed one's log."""

    ok: bool
    reason: str
    failed_component: str | None
    returncodes: dict[str, int | None]
    interrupted: bool
    log_tail: str = ""
    faults: tuple[str, ...] = ()  # injected deaths and restarts, in order
    #: still running at the end of their stop's grace, so SIGKILLed: their logs end early
    killed_at_stop: tuple[str, ...] = ()


@dataclass
class _Proc:
    component: Component
    popen: subprocess.Popen[bytes]
    log: Path
    reaped: bool = field(default=False)
    killed: bool = field(default=False)  # its one injected kill happened


class _TerminatedError(Exception):
    """SIGTERM or SIGHUP to the launcher during wait(): handled like Ctrl-C."""


def _raise_terminated(signum: int, _frame: object) -> None:
    raise _TerminatedError(signal.Signals(signum).name)


def _peek(popen: subprocess.Popen[bytes]) -> int | None:
    """Exit status of a child without reaping it (the pid, hence its group id, stays reserved)."""
    if popen.returncode is not None:
        return popen.returncode
    try:
        info = os.waitid(os.P_PID, popen.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT)
    except ChildProcessError:  # reaped by someone else
        return popen.poll()
    if info is None:
        return None
    return info.si_status if info.si_code == os.CLD_EXITED else -info.si_status


def _killpg(proc: _Proc, sig: signal.Signals) -> None:
    # returncode set means the pid was reaped (by us or a stray poll()): its group id is not ours.
    if proc.popen.returncode is None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.popen.pid, sig)


def _stop_all(procs: list[_Proc], grace: float) -> list[_Proc]:
    """SIGTERM every group, wait up to ``grace`` s for the leaders, ask the ones still running for
    their stacks (STACK_DUMP_SIGNAL), SIGKILL every group, reap. Takes at most grace +
    STACK_DUMP_WAIT_S + REAP_TIMEOUT_S seconds; safe to call again (continues where it left).
    Returns the ones whose leader was still running at the end of the grace."""
    live = [p for p in procs if not p.reaped]
    for p in live:
        _killpg(p, signal.SIGTERM)
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and any(_peek(p.popen) is None for p in live):
        time.sleep(0.01)
    hung = [p for p in live if _peek(p.popen) is None]
    dumping = [p for p in hung if p.component.dumps_stack]
    for p in dumping:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(p.popen.pid, STACK_DUMP_SIGNAL)
    if dumping:
        time.sleep(STACK_DUMP_WAIT_S)
    for p in live:  # also hits grandchildren left in a group whose leader already exited
        _killpg(p, signal.SIGKILL)
    deadline = time.monotonic() + REAP_TIMEOUT_S
    for p in live:
        try:
            p.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            p.reaped = True
        except subprocess.TimeoutExpired:  # uninterruptible sleep; retried by the next stop()
            pass
    return hung


def tail_of_log(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    """The last ``lines`` lines of a log (of its last 64 kB), decoded leniently."""
    try:
        with path.open("rb") as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - 64 * 1024))
            text = f.read().decode("utf-8", errors="replace")
    except OSError as exc:
        return f"(log unreadable: {exc})"
    return "\n".join(text.splitlines()[-lines:])


def _describe(rc: int) -> str:
    signals = {int(s): s.name for s in signal.Signals}
    return f"exit {rc}, {signals[-rc]}" if -rc in signals else f"exit {rc}"


class Launcher:
    """Runs ``components``, each logging stdout and stderr to ``log_dir/<name>.log``.

    ``env``: variables set over the launcher's own environment (PYTHONUNBUFFERED=1 by default, so
    a killed Python component's log is complete). Use as ``with Launcher(...) as launcher:
    result = launcher.wait()``; stop() also runs when the object is collected or at exit.
    """

    def __init__(
        self, components: Iterable[Component], log_dir: Path, env: dict[str, str] | None = None
    ) -> None:
        self.components = list(components)
        names = [c.name for c in self.components]
        if len(set(names)) != len(names):
            raise ValueError(f"component names must be unique, got {names}")
        if sum(c.role == "main" for c in self.components) > 1:
            raise ValueError("at most one component may have role 'main'")
        self.log_dir = Path(log_dir)
        self.env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self._procs: list[_Proc] = []
        self._killed_at_stop: list[str] = []
        self._started = 0.0
        self._finalizer = weakref.finalize(self, _stop_all, self._procs, 1.0)

    def log_path(self, name: str) -> Path:
        return self.log_dir / f"{name}.log"

    @property
    def pids(self) -> dict[str, int]:
        """Pid (= process-group id) of every started component."""
        return {p.component.name: p.popen.pid for p in self._procs}

    def _spawn(self, c: Component, argv: list[str], mode: str) -> subprocess.Popen[bytes]:
        with self.log_path(c.name).open(mode) as out:
            popen = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                env=self.env,
                start_new_session=True,
            )
        for hook in SPAWN_HOOKS:
            hook(popen)
        return popen

    def start(self) -> None:
        """Spawn every component in order; if one cannot be spawned, stop the others and raise."""
        if self._procs:
            raise RuntimeError("launcher already started")
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._started = time.monotonic()
        try:
            for c in self.components:
                self._procs.append(_Proc(c, self._spawn(c, c.argv, "wb"), self.log_path(c.name)))
        except BaseException:
            self.stop()
            raise

    @property
    def killed_at_stop(self) -> tuple[str, ...]:
        """Components still running at the end of a stop's grace (then SIGKILLed), in order."""
        return tuple(self._killed_at_stop)

    def returncodes(self) -> dict[str, int | None]:
        return {p.component.name: _peek(p.popen) for p in self._procs}

    def _bury(self, p: _Proc) -> None:
        """Kill what is left of a crashed component's group, then reap its leader."""
        _killpg(p, signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.popen.wait(timeout=REAP_TIMEOUT_S)
            p.reaped = True

    def _restart(self, p: _Proc) -> None:
        c = p.component
        with p.log.open("ab") as out:
            out.write(f"--- launcher: {c.name} restarted ---\n".encode())
        p.popen = self._spawn(c, c.restart_argv or c.argv, "ab")
        p.reaped = False

    def wait(
        self,
        poll: float = 0.05,
        on_poll: Callable[[float], object] | None = None,
        on_fault: Callable[[str], object] | None = None,
    ) -> LaunchResult:
        """Watch the components every ``poll`` s until the main one exits with 0 (ok), any other
        exit happens (failed), or Ctrl-C / SIGTERM / SIGHUP (interrupted); then stop() them all.
        ``on_poll(elapsed_s)`` is called on every poll, e.g. to print progress; ``on_fault(text)``
        at every injected death and restart (module docstring)."""
        if not self._procs:
            raise RuntimeError("launcher not started")
        previous = {}
        with contextlib.suppress(ValueError):  # ValueError: not the main thread, leave them alone
            for sig in (signal.SIGTERM, signal.SIGHUP):
                previous[sig] = signal.signal(sig, _raise_terminated)
        main = [p for p in self._procs if p.component.role == "main"]
        failed: _Proc | None = None
        ended_by: _Proc | None = None  # the service whose exit 0 ended a run without its main
        main_lost = False
        finished = False
        restarts: dict[int, float] = {}  # index in _procs -> monotonic time of the restart
        gone: set[int] = set()  # indices killed by their fault and not (yet) restarted
        faults: list[str] = []

        def fault(text: str) -> None:
            faults.append(text)
            if on_fault is not None:
                on_fault(text)

        rc = 0
        interrupted = ""
        try:
            while True:
                if main and not main_lost and _peek(main[0].popen) == 0:
                    break
                now = time.monotonic()
                for i, p in enumerate(self._procs):
                    if i in gone or (code := _peek(p.popen)) is None:
                        continue
                    c = p.component
                    if c.injected_kill and not p.killed and code == -signal.SIGKILL:
                        p.killed = True
                        gone.add(i)
                        self._bury(p)
                        text = (
                            f"{c.name} killed (injected fault) at {now - self._started:.1f} s wall"
                        )
                        if c.restart_after is not None:
                            restarts[i] = now + c.restart_after
                            text += f"; restart in {c.restart_after:g} s"
                        elif c.role == "main":
                            main_lost = True
                            text += "; the run goes on without it"
                        fault(text)
                        continue
                    if c.role == "main" and code == 0:
                        finished = True  # it ended while another one was looked at
                    elif main_lost and code == 0 and c.role == "service":
                        ended_by = p
                    else:
                        failed, rc = p, code
                    break
                if finished or failed is not None or ended_by is not None:
                    break
                for i, due in list(restarts.items()):
                    if now >= due:
                        del restarts[i]
                        gone.discard(i)
                        self._restart(self._procs[i])
                        fault(f"{self._procs[i].component.name} restarted")
                if on_poll is not None:
                    on_poll(time.monotonic() - self._started)
                time.sleep(poll)
        except KeyboardInterrupt:
            interrupted = "Ctrl-C"
        except _TerminatedError as exc:
            interrupted = str(exc)
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
            # a death stops the others at once (issue 5: within 2 s); a finished or interrupted
            # run gives them time to write their logs and exit lines on a loaded machine
            self.stop(DEATH_GRACE_S if failed is not None else END_GRACE_S)
        codes = self.returncodes()
        done = tuple(faults)
        stuck = self.killed_at_stop
        if interrupted:
            reason = f"interrupted ({interrupted}); all components stopped"
            return LaunchResult(False, reason, None, codes, True, faults=done, killed_at_stop=stuck)
        if ended_by is not None:
            name = main[0].component.name
            reason = f"{name} lost (injected fault); {ended_by.component.name} ended the run"
            return LaunchResult(
                False, reason, None, codes, False, faults=done, killed_at_stop=stuck
            )
        if failed is None:
            reason = f"{main[0].component.name} finished"
            return LaunchResult(True, reason, None, codes, False, faults=done, killed_at_stop=stuck)
        # a service exiting at all, or anything killed by a signal, died; main exiting != 0 failed
        died = failed.component.role != "main" or (rc is not None and rc < 0)
        name, verb = failed.component.name, "died" if died else "failed"
        reason = f"{name} {verb} ({_describe(rc)}); see {failed.log}"
        tail = tail_of_log(failed.log)
        return LaunchResult(False, reason, name, codes, False, tail, done, stuck)

    def stop(self, grace: float = 1.0) -> None:
        """SIGTERM each component's process group, SIGKILL it after ``grace`` s, reap everything.

        Returns within grace + 0.7 s; idempotent and safe in ``finally:``."""
        for p in _stop_all(self._procs, grace):
            if p.component.name not in self._killed_at_stop:
                self._killed_at_stop.append(p.component.name)
        if all(p.reaped for p in self._procs):
            self._finalizer.detach()

    def __enter__(self) -> Launcher:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()
