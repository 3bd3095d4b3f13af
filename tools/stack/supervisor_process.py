"""``awe-sitl supervisor``: the process that runs the mission (the supervisor's phase machine or a
scripted job). It reaches the drone only through MAVLink, as a client of the flight software
(telemetry in, commands out), and the winch controller only through Zenoh. It is the Zenoh hub.

At each telemetry bundle (one per mission instant) it reads the winch report, the anemometer and
the ground truth of the same time stamp, updates the mission, sends its commands, answers the
bundle's TIMESYNC (in lockstep the flight software waits for that answer) and publishes the winch
set-point. When the mission is done it writes summary.json and exits 0; the launcher then stops
the others.

Over a lossy link (docs/links.md, "Lockstep over a lossy link"): a bundle it has already answered
(the flight software did not get the answer and sent it again) gets the same answer again; its
commands are numbered and repeated at every mission instant until acknowledged
(:mod:`links.command_sequence`).

Parameters (docs/links.md, "Parameters"): the PARAM_SET frames of a bundle are a ground tool's
sets the vehicle forwarded. Each is answered, before the bundle's TIMESYNC, with a PARAM_VALUE of
the value in force in the supervisor's copy after it (the new one when taken) and a STATUSTEXT
when refused or applied later (groundstation/param_owner.py). A change of the winch's groups is
published on ``winch/controller/params`` before the set-point of the same instant, and again every
WINCH_PARAMS_PERIOD s, so a lost record or a restarted winch controller is caught up.

Winch controller lost (its liveliness token gone while the supervisor waits for its report): the
mission goes on with the last report and ``winch_lost`` set, so the supervisor aborts towards
landing ("winch controller lost"); reports that come later (a restarted winch controller) are
read without waiting, the abort stands.
"""

from __future__ import annotations

import dataclasses
import time

import zenoh
from pymavlink.dialects.v20 import common as mavlink

from groundstation.param_owner import GroundParams, ParamAnswer
from groundstation.supervisor import WinchMode
from links.command_sequence import CommandReceiver, CommandSender, numbered_params
from links.ground import AWE_FLIGHT_COMMAND, DroneTelemetry, TelemetryAssembler, tether_values
from links.param_names import PARAM_TABLE, encode_value
from links.status_text import StatusTextChunker
from links.winch import Anemometer, Truth, WinchParams, WinchReport, WinchSetpoint
from tools.missions.mission import (
    MISSION_COLUMNS,
    Mission,
    MissionInputs,
    MissionOutput,
    TruthView,
)
from tools.run_folder import TimeSeriesLog, per_second, write_json
from tools.stack.component import ComponentContext
from tools.stack.kill_fault import kill_if_due
from tools.stack.liveliness import Liveliness, record_at
from tools.stack.mavlink_udp import MavlinkUdp, link_counters, link_faults
from tools.stack.zenoh_link import ZenohLinks, session_config

SYSTEM_ID = 255  # a ground station's MAVLink ids
#: The goodbye HEARTBEAT goes out this many times, one datagram each: over a lossy link
#: (faults.ground_loss = 0.2) all three are lost once in 125 runs.
GOODBYES = 3
COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER


#: Real time: the winch controller is lost when its liveliness token has been gone, and no report
#: has come, for this long [s, wall clock, counted while the supervisor runs].
REALTIME_WINCH_SILENCE_S = 1.0
#: The winch parameters are published again this often [s, simulated] once a tool changed them.
WINCH_PARAMS_PERIOD = 1.0


def _heartbeat(ground: MavlinkUdp, state: int) -> mavlink.MAVLink_message:
    """The supervisor's HEARTBEAT: ACTIVE announces it, POWEROFF says that the mission ended."""
    return ground.mav.heartbeat_encode(
        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, state
    )


def _next_telemetry(
    ground: MavlinkUdp,
    assembler: TelemetryAssembler,
    timeout: float,
    announce: bool,
    sender: CommandSender,
    param_sets: list,
) -> DroneTelemetry:
    """The next telemetry bundle; with ``announce``, heartbeats tell the flight software where the
    supervisor is. The acknowledgements of our commands that arrive meanwhile go to ``sender``,
    the forwarded PARAM_SET frames to ``param_sets``."""
    hello = _heartbeat(ground, mavlink.MAV_STATE_ACTIVE) if announce else None

    def bundle(msgs: list) -> DroneTelemetry | None:
        done = None
        for m in msgs:
            if m.get_type() == "COMMAND_ACK" and m.command == AWE_FLIGHT_COMMAND:
                sender.on_ack(m.result_param2, m.result)
                continue
            if m.get_type() == "PARAM_SET":
                param_sets.append(m)
                continue
            done = assembler.add(m) or done
        return done

    return ground.wait_for(bundle, timeout, "telemetry from the flight software", hello)


def _operator_messages(
    mav,
    tm: DroneTelemetry,
    winch: WinchReport,
    out: MissionOutput,
    numbers: tuple[int | None, ...],
    requests: CommandReceiver,
    texts: StatusTextChunker,
) -> list:
    """Tether and winch telemetry and the generation's phase and cycle (NAMED_VALUE_FLOAT), the
    mission's events (STATUSTEXT) and its answers to the operator's requests (COMMAND_ACK, with
    the request's sequence number ``numbers`` in result_param2; ``requests`` remembers them)."""
    ms = tm.time_usec // 1000
    phase = -1.0 if out.phase is None else float(out.phase)  # < 0: no generation
    msgs = tether_values(
        mav, ms, phase, out.cycle, winch.tether_force, winch.tether_length, winch.reel_speed,
        winch.mode,
    )  # fmt: skip
    for event in out.events:
        msgs += texts.messages(event, mavlink.MAV_SEVERITY_NOTICE)
    # a job that does not take operator requests answers UNSUPPORTED
    answers = out.answers + [mavlink.MAV_RESULT_UNSUPPORTED] * (len(tm.operator) - len(out.answers))
    for request, result, seq in zip(tm.operator, answers, numbers, strict=True):
        requests.done(seq, result)
        msgs.append(mav.command_ack_encode(request.command, result, 0, seq or 0, 0, 0))
    return msgs


def _param_answers(mav, answers: list[ParamAnswer], texts: StatusTextChunker) -> list:
    """PARAM_VALUE of the value in force for each forwarded set, and a STATUSTEXT with the reason
    (refused) or when it applies (the vehicle relays it to the ground tools)."""
    msgs = []
    for a in answers:
        e = a.entry
        msgs.append(
            mav.param_value_encode(
                e.param_id.encode(), encode_value(e, a.value), e.param_type, len(PARAM_TABLE),
                PARAM_TABLE.index(e),
            )
        )  # fmt: skip
        if a.refused is not None:
            text, severity = f"{e.param_id}: {a.refused}", mavlink.MAV_SEVERITY_WARNING
        elif a.note is not None:
            text, severity = f"{e.param_id}: {a.note}", mavlink.MAV_SEVERITY_INFO
        else:
            continue
        msgs += texts.messages(text, severity)
    return msgs


def _at_time(report: WinchReport, time_usec: int) -> WinchReport:
    """Real time: the newest winch report brought to the telemetry's time stamp (the tether
    length moved on at the reel speed). A report older than the drone's position it is compared
    with (the tether-break cue's reach, docs/supervisor.md) would put a drone flying out beyond
    its tether by its speed times the report's age: on a loaded machine a few metres."""
    age = max(0.0, (time_usec - report.time_usec) * 1e-6)
    if age == 0.0 or report.time_usec == 0:
        return report
    length = report.tether_length + report.reel_speed * age
    return dataclasses.replace(report, time_usec=time_usec, tether_length=length)


def run_supervisor(ctx: ComponentContext, mission: Mission) -> None:
    st = ctx.params.stack
    # no lockstep spin (tools.stack.component.lockstep_spin): the telemetry comes only every
    # 40 ms of simulated time, so the wait would spin its first ms and sleep anyway
    ground = MavlinkUdp(
        SYSTEM_ID, COMPONENT_ID, peer=(ctx.host, ctx.ports.ground), only_peer=True,
        faults_out=link_faults(ctx.params.faults, "ground", "supervisor/supervisor"),
    )  # fmt: skip
    assembler = TelemetryAssembler()
    sender = CommandSender()  # our commands to the vehicle, repeated until acknowledged
    requests = CommandReceiver()  # the operator's requests, each handled once
    texts = StatusTextChunker()  # numbers the long texts the vehicle relays
    cfg = session_config(ctx.host, ctx.ports.zenoh, True, st.zenoh_protocol, st.zenoh_config_file)
    transport = "realtime" if ctx.realtime else "lockstep"
    try:
        with (
            zenoh.open(cfg) as session,
            TimeSeriesLog(
                ctx.out / "mission.csv", MISSION_COLUMNS, per_second(ctx.params.supervisor.rate_hz)
            ) as log,
            ZenohLinks(ctx, session) as z,
            link_counters(ctx, {"supervisor": ground}),
        ):
            _token = session.liveliness().declare_token(f"{st.key_prefix}/supervisor/alive")
            report_in = z.inbox(WinchReport)
            wind_in = z.inbox(Anemometer)
            truth_in = z.inbox(Truth)
            setpoint_out = z.outbox(WinchSetpoint)
            params_out = z.outbox(WinchParams)
            owner = GroundParams(ctx.params)
            param_sets: list = []
            winch_params_due = 0.0  # simulated time [s] of the next WinchParams record
            winch = Liveliness(session, st.key_prefix, "winch")
            setpoint_out.wait_subscribed(st.startup_timeout)
            timeout = st.startup_timeout
            announce = True
            kill_time = ctx.params.faults.kill_supervisor_time
            winch_lost = False
            missing_since: float | None = None  # real time: token gone, no report, since [s]
            # before any report: the tether as it starts (a winch controller lost that early)
            report = WinchReport(0, ctx.params.tether.initial_length, 0.0, 0.0, WinchMode.LOW_FORCE)
            reported = False
            said_lost = False
            latest: dict[str, object] = {}
            answered = -1  # time stamp of the last bundle answered [us]
            answer = b""  # the datagram that answered it
            while not mission.done:
                tm = _next_telemetry(ground, assembler, timeout, announce, sender, param_sets)
                kill_if_due(ctx, tm.t, kill_time)
                announce = False
                if tm.time_usec <= answered:  # a repeat, or a late copy of an old bundle
                    if tm.time_usec == answered:
                        ground.send_datagram(answer)
                    assembler.refused.clear()  # answered with the first copy
                    param_sets.clear()  # the vehicle sends them again until answered
                    continue
                # the operator's requests not seen before go to the mission; a copy gets the
                # answer the first one had
                fresh, numbers = [], []
                for request, seq in zip(tm.operator, assembler.operator_numbers, strict=True):
                    if (result := requests.check(seq)) is None:
                        fresh.append(request)
                        numbers.append(seq)
                    else:
                        ground.send(
                            ground.mav.command_ack_encode(request.command, result, 0, seq, 0, 0)
                        )
                tm = dataclasses.replace(tm, operator=tuple(fresh))
                if "w" not in latest:  # the first instant: first the wind before the run
                    for reading in wind_in.before(0, timeout):
                        mission.observe_wind(reading.time_usec * 1e-6, reading.wind_speed)
                if ctx.realtime:
                    for name, inbox in (("w", wind_in), ("t", truth_in)):
                        latest[name] = inbox.latest() or latest.get(name) or inbox.next(timeout)
                    new = report_in.latest()
                    if new is None and not reported and not winch_lost:
                        new = report_in.next(timeout)  # the first one: wait for it
                    # a token gone for a moment (a process, or this one, the hub, starved past
                    # its Zenoh lease on a loaded machine) is not a lost controller: it is lost
                    # when no report comes either, for a while of our own running time
                    now = time.monotonic()
                    if new is not None or not winch.lost:
                        missing_since = None
                    elif missing_since is None:
                        missing_since = now
                    silent = (
                        missing_since is not None and now - missing_since > REALTIME_WINCH_SILENCE_S
                    )
                    winch_lost = winch_lost or silent
                elif winch_lost:
                    new = report_in.latest()
                else:
                    new = record_at(report_in, tm.time_usec, timeout, winch)
                    winch_lost = new is None
                if not ctx.realtime:
                    latest["w"] = wind_in.at(tm.time_usec, timeout)
                    latest["t"] = truth_in.at(tm.time_usec, timeout)
                if new is not None:
                    report, reported = new, True
                events = []
                if winch_lost and not said_lost:
                    said_lost = True
                    ctx.log(f"winch controller lost at t = {tm.t:.3f} s: aborting")
                    events.append("Winch controller lost: landing")
                inputs = MissionInputs(
                    t=tm.t,
                    drone=tm,
                    winch=_at_time(report, tm.time_usec) if ctx.realtime else report,
                    wind_speed=latest["w"].wind_speed,  # type: ignore[attr-defined]
                    truth=TruthView(latest["t"]),  # type: ignore[arg-type]
                    winch_lost=winch_lost,
                )
                # the ground tools' parameter sets, before the instant: a phase entered now
                # takes them (the vehicle sent them with this bundle)
                answers = []
                for m in param_sets:
                    a = owner.handle(m.param_id, m.param_value, m.param_type, mission,
                                     not winch_lost and not winch.lost)  # fmt: skip
                    if a is not None:
                        answers.append(a)
                        if a.changed:
                            ctx.log(f"parameter {a.entry.key} = {a.value} at t = {tm.t:.3f} s"
                                    + (f" ({a.note})" if a.note else ""))  # fmt: skip
                        if a.winch and a.changed:
                            winch_params_due = 0.0  # publish the new revision now
                param_sets.clear()
                out = mission.update(inputs)
                out.events[:0] = events
                for command, reason, seq in assembler.refused:  # requests that did not decode
                    out.events.append(f"Refused: {reason}")
                    ground.send(
                        ground.mav.command_ack_encode(
                            command, mavlink.MAV_RESULT_DENIED, 0, seq or 0, 0, 0
                        )
                    )
                assembler.refused.clear()
                # the new commands, after the ones not yet acknowledged, in one datagram
                if numbered := sender.to_send(out.commands):
                    ground.send(
                        *(
                            ground.mav.command_long_encode(
                                st.system_id, 1, AWE_FLIGHT_COMMAND, 0, *numbered_params(cmd, seq)
                            )
                            for seq, cmd in numbered
                        )
                    )
                # for the operator: the vehicle relays these to the ground tools
                operator = [
                    *_operator_messages(
                        ground.mav, tm, inputs.winch, out, tuple(numbers), requests, texts
                    ),
                    *_param_answers(ground.mav, answers, texts),
                ]
                if mission.done:  # goodbye: the flight software must not take it for a crash
                    ground.send(*operator)
                    log.write(mission.log_row())
                    for _ in range(GOODBYES):
                        ground.send(_heartbeat(ground, mavlink.MAV_STATE_POWEROFF))
                    break
                # the answer, after the operator's messages in the same datagram (one wake-up of
                # the flight software, which handles them in order): tc1 = our clock (never 0),
                # ts1 = the request's stamp. A repeated bundle gets the TIMESYNC frame alone.
                frames = ground.pack(
                    *operator, ground.mav.timesync_encode(time.monotonic_ns(), tm.time_usec * 1000)
                )
                ground.send_datagram(b"".join(frames))
                answer = frames[-1]
                answered = tm.time_usec
                log.write(mission.log_row())
                if owner.revision > 0 and tm.t >= winch_params_due:
                    params_out.put(WinchParams.of(owner.params, tm.time_usec, owner.revision))
                    winch_params_due = tm.t + WINCH_PARAMS_PERIOD
                if out.winch is not None:
                    setpoint_out.put(out.winch)
                timeout = st.lockstep_timeout
    finally:
        summary = mission.summary()
        summary["transport"] = transport
        summary["commands"] = {
            "sent": sender.sent,
            "repeated": sender.repeats,
            "unacknowledged": sender.unacknowledged,
        }
        write_json(ctx.out / "summary.json", summary)
