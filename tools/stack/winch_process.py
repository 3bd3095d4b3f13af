"""``awe-sitl winch``: the winch-controller process. Reaches the drive and the supervisor only
through Zenoh: drive state in, torque out; report out at every mission instant, and the
supervisor's set-point for it applied at the next winch instant (in lockstep it waits for it
there).

Supervisor lost (its liveliness token gone): the controller stops waiting for set-points and
holds the tether (mode HOLD, awe_core/tension_hold.py) while the flight software lands the drone;
a set-point that arrives later (a restarted supervisor) is applied, and lockstep resumes. The
token is declared only once the subscribers and publishers are matched, so a restarted winch
controller is ready for the drive's next state when the drive sees it back.

Parameters (``winch/controller/params``, a ground tool's set forwarded by the supervisor): a record
whose values differ from the node's (the revision is for the log only: a restarted supervisor
counts from 1 again) is validated as a tree (refused and counted otherwise) and taken by the node at
the next winch instant: ``low_force`` at once, ``winch_control`` at the next mode change. Each step
is a log line.
"""

from __future__ import annotations

import zenoh

from awe_core.params import ConfigError, Params
from groundstation.supervisor import WinchMode
from groundstation.winch_node import WinchNode
from links.winch import (
    WINCH_PARAM_FIELDS,
    DriveCommand,
    DriveState,
    WinchParams,
    WinchReport,
    WinchSetpoint,
)
from tools.stack.component import ComponentContext
from tools.stack.kill_fault import kill_if_due
from tools.stack.liveliness import Liveliness, record_at, token_key
from tools.stack.zenoh_link import ZenohLinks, session_config


def run_winch(ctx: ComponentContext) -> None:
    params, s = ctx.params, ctx.schedule
    st = params.stack
    kill_time = params.faults.kill_winch_time
    node = WinchNode(params)
    cfg = session_config(ctx.host, ctx.ports.zenoh, False, st.zenoh_protocol, st.zenoh_config_file)
    with zenoh.open(cfg) as session, ZenohLinks(ctx, session) as z:
        drive_in = z.inbox(DriveState)
        setpoint_in = z.inbox(WinchSetpoint)
        params_in = z.inbox(WinchParams)
        seen: tuple[float, ...] | None = None  # the values of the last record taken or refused
        torque_out = z.outbox(DriveCommand)
        report_out = z.outbox(WinchReport)
        supervisor = Liveliness(session, st.key_prefix, "supervisor")
        for out in (torque_out, report_out):
            out.wait_subscribed(st.startup_timeout)
        _token = session.liveliness().declare_token(token_key(st.key_prefix, "winch"))
        ctx.log("drive and supervisor connected")
        timeout = st.startup_timeout
        asked: int | None = None  # time stamp of the report whose set-point is still due
        supervisor_lost = False
        while True:
            drive = drive_in.next(timeout)
            kill_if_due(ctx, drive.time_usec * 1e-6, kill_time)
            if ctx.realtime or supervisor_lost:
                setpoint = setpoint_in.latest()
            elif asked is not None:  # the last mission instant's set-point applies now
                setpoint = record_at(setpoint_in, asked, timeout, supervisor)
            else:
                setpoint = None
            asked = None
            t = drive.time_usec * 1e-6
            rec = params_in.latest()  # every second once a tool set one: mostly repeats
            if rec is not None and rec.values != seen:
                seen = rec.values
                if rec.values != node.param_values():
                    try:
                        new = rec.tree(node.params)
                    except ConfigError as exc:
                        params_in.rejected += 1  # counted with the records that did not decode
                        ctx.log(f"winch parameters revision {rec.revision} refused: {exc}")
                    else:
                        ctx.log(f"winch parameters revision {rec.revision} at t = {t:.3f} s: "
                                + _changes(node.pending or node.params, new))  # fmt: skip
                        node.take_params(new)
            if setpoint is not None:
                if supervisor_lost:
                    ctx.log(f"supervisor back at t = {drive.time_usec * 1e-6:.3f} s")
                    supervisor_lost = False
                if node.set_setpoint(setpoint):
                    ctx.log(f"winch_control applied at t = {t:.3f} s, entering mode "
                            f"{WinchMode(setpoint.mode).name}")  # fmt: skip
            elif not supervisor_lost and supervisor.lost:
                supervisor_lost = True
                node.station.set_mode(WinchMode.HOLD)
                ctx.log(f"supervisor lost at t = {drive.time_usec * 1e-6:.3f} s: tension hold")
            if s.step_of(drive.time_usec) % s.mission == 0:
                report_out.put(node.report(drive))
                asked = drive.time_usec
            torque_out.put(node.update(drive))
            timeout = st.lockstep_timeout


def _changes(old: Params, new: Params) -> str:
    """The fields that differ, each with when it applies."""
    parts = []
    for key in WINCH_PARAM_FIELDS:
        group, _, name = key.partition(".")
        a, b = getattr(getattr(old, group), name), getattr(getattr(new, group), name)
        if a != b:
            when = "at once" if group == "low_force" else "at the next mode change"
            parts.append(f"{key} {a:g} -> {b:g} ({when})")
    return ", ".join(parts) or "no change"
