"""What every process of the stack shares: its options, ports, the run folder's log files, and a
clean ending on SIGTERM/Ctrl-C (logs flushed, sessions closed, exit 0)."""

from __future__ import annotations

import errno
import faulthandler
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import zenoh

from awe_core.params import Params
from awe_core.schedule import Schedule
from tools.stack.errors import LinkTimeoutError
from tools.stack.launcher import STACK_DUMP_SIGNAL
from tools.stack.ports import Ports, ports_for

#: Exit status of a component that gave up on a peer (lockstep timeout, lost link).
EXIT_LINK_LOST = 3


class StoppedError(BaseException):
    """Raised in the main thread by SIGTERM or SIGINT: end the loop, flush, exit 0. Not an
    Exception, as KeyboardInterrupt is not: library code that catches every Exception must not
    swallow it (pymavlink's parser turns one raised while it builds a message into BAD_DATA)."""


@dataclass(frozen=True)
class ComponentContext:
    name: str
    params: Params
    schedule: Schedule
    ports: Ports
    out: Path
    realtime: bool
    speed: float  # simulated seconds per wall-clock second in real time

    @staticmethod
    def make(
        name: str, params: Params, instance: int, out: Path, realtime: bool, speed: float
    ) -> ComponentContext:
        st = params.stack
        base = Ports(st.hil_port, st.ground_port, st.zenoh_port, st.gcs_port, st.api_port)
        out.mkdir(parents=True, exist_ok=True)
        return ComponentContext(
            name,
            params,
            Schedule.from_params(params),
            ports_for(instance, base),
            out,
            realtime,
            speed,
        )

    @property
    def host(self) -> str:
        return self.params.stack.host

    def log(self, message: str) -> None:
        print(f"{self.name}: {message}", file=sys.stderr, flush=True)


#: Overrides stack.realtime_priority when set (the test suite sets 0: two test stacks at SCHED_FIFO,
#: a real-time loop spinning the end of its period among them, starve pytest, the tools under test
#: and each other on two cores).
REALTIME_PRIORITY_ENV = "AWE_SITL_REALTIME_PRIORITY"


def _realtime_priority(ctx: ComponentContext) -> None:
    """Ask for a real-time scheduling priority, if the OS allows it: a woken component then runs at
    once instead of queueing behind other work (lockstep hands off about 400 times per simulated
    second; +20 % real-time factor measured), and the real-time loop keeps its period. Every
    component blocks or sleeps between its steps, and the kernel's RT throttling bounds it anyway."""
    priority = ctx.params.stack.realtime_priority
    if (override := os.environ.get(REALTIME_PRIORITY_ENV)) is not None:
        priority = int(override)
    if priority <= 0 or not hasattr(os, "sched_setscheduler"):
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        ctx.log(f"no real-time priority ({exc.strerror}); runs slower and less regularly")


def lockstep_spin(ctx: ComponentContext) -> float:
    """How long this process's lockstep waits on MAVLink poll before they sleep [s]:
    ``stack.lockstep_spin`` in lockstep at a real-time priority, else 0. At a real-time priority
    the woken components run at once, the spinning ones yield to them, and the kernel's RT
    throttling leaves the rest of the machine its share. Without it, other work shares the cores
    by CFS, and spinning took CPU from the components it waits for (4.4x against 5.1x with load
    on two cores, docs/links.md)."""
    if ctx.realtime or not hasattr(os, "sched_getscheduler"):
        return 0.0
    if os.sched_getscheduler(0) not in (os.SCHED_FIFO, os.SCHED_RR):
        return 0.0
    return ctx.params.stack.lockstep_spin


def run_component(ctx: ComponentContext, body: Callable[[], None]) -> int:
    """Run ``body`` until it returns or a stop signal arrives; the exit status."""

    def stop(signum: int, _frame: object) -> None:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise StoppedError(signal.Signals(signum).name)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    # written by the C handler, so also when the main thread is held inside a library call
    faulthandler.register(STACK_DUMP_SIGNAL, file=sys.stderr, all_threads=True)
    _realtime_priority(ctx)
    profile = os.environ.get("AWE_SITL_PROFILE", "").split(",")
    try:
        return _run_body(ctx, body, profile)
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a late stop must not cut the last line
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        _log_cpu(ctx)


def _log_cpu(ctx: ComponentContext) -> None:
    """Log the process's CPU time (all its threads, Zenoh's included) and the main thread's
    (Python's own work): bench/stack.py reads them."""
    t = os.times()
    ctx.log(
        f"cpu: user {t.user:.3f} s sys {t.system:.3f} s, main thread {time.thread_time():.3f} s"
    )


def _run_body(ctx: ComponentContext, body: Callable[[], None], profile: list[str]) -> int:
    try:
        if ctx.name in profile:  # performance work: AWE_SITL_PROFILE=sim,firmware
            import cProfile

            with cProfile.Profile() as prof:
                try:
                    body()
                finally:
                    prof.dump_stats(ctx.out / f"profile-{ctx.name}.prof")
        else:
            body()
    except StoppedError as exc:
        ctx.log(f"stopped ({exc})")
    except LinkTimeoutError as exc:
        ctx.log(f"error: {exc}")
        return EXIT_LINK_LOST
    except OSError as exc:
        if exc.errno != errno.EADDRINUSE:
            raise
        ctx.log(f"error: a port is in use ({exc.strerror}); another stack with this --instance?")
        return EXIT_LINK_LOST
    except zenoh.ZError as exc:  # e.g. the hub's port is taken
        ctx.log(f"error: zenoh: {exc}")
        return EXIT_LINK_LOST
    return 0
