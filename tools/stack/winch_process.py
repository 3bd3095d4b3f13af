"""``awe-sitl winch``: the winch-controller process. Reaches the drive and the supervisor only
through Zenoh: drive state in, torque out; report out at every mission instant, and the
supervisor's set-point for it applied at the next winch instant (in lockstep it waits for it
there)."""

from __future__ import annotations

import zenoh

from groundstation.winch_node import WinchNode
from links.winch import DriveCommand, DriveState, WinchReport, WinchSetpoint
from tools.stack.component import ComponentContext
from tools.stack.zenoh_link import ZenohLinks, session_config


def run_winch(ctx: ComponentContext) -> None:
    params, s = ctx.params, ctx.schedule
    st = params.stack
    node = WinchNode(params)
    cfg = session_config(ctx.host, ctx.ports.zenoh, False, st.zenoh_protocol, st.zenoh_config_file)
    with zenoh.open(cfg) as session, ZenohLinks(ctx, session) as z:
        _token = session.liveliness().declare_token(f"{st.key_prefix}/winch/alive")
        drive_in = z.inbox(DriveState)
        setpoint_in = z.inbox(WinchSetpoint)
        torque_out = z.outbox(DriveCommand)
        report_out = z.outbox(WinchReport)
        for out in (torque_out, report_out):
            out.wait_subscribed(st.startup_timeout)
        ctx.log("drive and supervisor connected")
        timeout = st.startup_timeout
        asked: int | None = None  # time stamp of the report whose set-point is still due
        while True:
            drive = drive_in.next(timeout)
            if ctx.realtime:
                setpoint = setpoint_in.latest()
            elif asked is not None:  # the last mission instant's set-point applies now
                setpoint, asked = setpoint_in.at(asked, timeout), None
            else:
                setpoint = None
            if setpoint is not None:
                node.set_setpoint(setpoint)
            if s.step_of(drive.time_usec) % s.mission == 0:
                report_out.put(node.report(drive))
                asked = drive.time_usec
            torque_out.put(node.update(drive))
            timeout = st.lockstep_timeout
