"""The injected crash of a component (faults.kill_winch_time, faults.kill_supervisor_time): at
that simulated time, read from its own inputs, the process sends itself SIGKILL, so nothing is
flushed or closed, as in a real crash. The launcher, told that this death is a fault, restarts
it after faults.restart_*_after wall seconds or lets the run go on without it."""

from __future__ import annotations

import os
import signal

from tools.stack.component import ComponentContext


def kill_if_due(ctx: ComponentContext, t: float, kill_time: float) -> None:
    """SIGKILL this process if ``kill_time`` >= 0 and the simulated time ``t`` [s] reached it."""
    if 0.0 <= kill_time <= t:
        ctx.log(f"fault: killed (SIGKILL) at t = {t:.3f} s (faults.kill_{ctx.name}_time)")
        os.kill(os.getpid(), signal.SIGKILL)
