"""``awe-sitl firmware``: the flight-software process, one fixed-rate loop (control.rate_hz) around
:class:`FlightNode` (estimator, commander, mode controllers, rate loop, mixer).

Links: the HIL link to the simulator (client) and the supervisor link (a MAVLink server on
``stack.ground_port``: it answers whoever writes to it first). At every mission instant it sends the
telemetry bundle, ended by a TIMESYNC request stamped with the sample time, and steps. In lockstep,
at the next instant it handles the supervisor's commands until the supervisor has answered that
TIMESYNC, and only then steps (the commands act one step after the mission instant, in-process
too, so the supervisor's work overlaps the next HIL round trip).
Real time: its own scheduler ticks at the fixed rate on the newest sample; the loop period is
measured and written to flight_timing.csv.

Lost datagrams (docs/links.md, "Lockstep over a lossy link"): while it waits for the supervisor's
answer it sends the bundle again (RESEND_FIRST, backing off); a HIL sample it has already answered
gets its actuator controls again; the supervisor's numbered commands are executed once each, in
order, and every copy is acknowledged (:mod:`links.command_sequence`).

Link failsafes (firmware_py/link_failsafe.py): in lockstep, an answer that does not come within
failsafe.supervisor_timeout (wall clock) means the supervisor is lost (in real time: no message
for that long, both simulated and wall-clock, so that `up --speed K` does not take a stall of
1/K s for a loss). The loop then steps on without waiting, forgets the supervisor's
address (a restarted supervisor is learned from its first datagram and re-joins lockstep), and
the failsafe holds, transitions, lands and disarms. After that landing, with the supervisor still
silent, the process exits 0: the launcher ends the run. A supervisor whose mission ended says so
(HEARTBEAT POWEROFF) and is then waited for as before. The ground-tool link's silence is watched
on the wall clock.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import Params
from firmware_py.flight_node import FLIGHT_COLUMNS, FlightNode
from firmware_py.flight_software import FlightSoftware
from firmware_py.generation import SupervisorGeneration
from firmware_py.link_failsafe import LinkFailsafe, apply_actions, view_of
from firmware_py.param_forwarding import SupervisorParams, differing
from links.command_sequence import CommandReceiver, CommandSender, numbered_params, sequence_of
from links.ground import AWE_FLIGHT_COMMAND, command_from_params, telemetry_messages
from links.hil import HilSample, actuator_message, hil_sample_from_messages
from links.param_names import encode_value
from links.signing import loose_permissions, read_key
from tools.run_folder import TimeSeriesLog, per_second
from tools.stack.component import ComponentContext, lockstep_spin
from tools.stack.errors import LinkTimeoutError
from tools.stack.gcs_link import GroundToolLink, signing_report
from tools.stack.mavlink_udp import MavlinkUdp, link_counters, link_faults

COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1
#: The supervisor's operator messages, passed on to the ground tools as the vehicle's own.
RELAYED = ("STATUSTEXT", "NAMED_VALUE_FLOAT")
#: Real time: the last part of each period is spun instead of slept [s]. On this 2-vCPU VM a sleep
#: wakes up to ~1 ms late under load; spinning the last 1 ms of the 4 ms period took the p99 of the
#: period's deviation from 1.06 ms to 0.11 ms (bench/stack.py), for a quarter of a core. At
#: --speed K the period is 4/K ms: the window shrinks with it, so that the spin stays a quarter of
#: a core (1 ms of a 1.33 ms period at K = 3 burnt three quarters, and two such test stacks on two
#: cores starved everything else).
SPIN_WINDOW = 0.001
SPIN_SHARE = 0.25
#: Real time: wall time without a new sample after which the sensors count as lost (SYS_STATUS
#: health, arming refused) [s]. On the wall clock, so that at --speed K a scheduling hiccup of a
#: loaded machine (tens of ms) is not taken for a silent simulator.
SENSOR_TIMEOUT = 0.5


class HilReceiver:
    """Pairs HIL_STATE_QUATERNION and HIL_SENSOR of the same time stamp into samples, newer than
    the last one taken. In lockstep a repeat of the last one (the simulator did not get the
    answer) gets the last answer again."""

    def __init__(self, hil: MavlinkUdp) -> None:
        self.hil = hil
        self._state = None
        self.last_time = -1  # time stamp of the last sample taken [us]
        self.last_answer = b""  # the datagram that answered it (lockstep)
        self.answer_repeats = True

    def answer(self, datagram: bytes) -> None:
        """Remember the datagram that answered the last sample."""
        self.last_answer = datagram

    def feed_all(self, msgs: list) -> list[HilSample]:
        """The samples among ``msgs`` newer than the last one taken, oldest first."""
        samples = []
        for m in msgs:
            kind = m.get_type()
            if kind == "HIL_STATE_QUATERNION":
                self._state = m
            elif (
                kind == "HIL_SENSOR"
                and self._state is not None
                and self._state.time_usec == m.time_usec
            ):
                if m.time_usec > self.last_time:
                    samples.append(hil_sample_from_messages(self._state, m))
                    self.last_time = m.time_usec
                    self.last_answer = b""
                elif m.time_usec == self.last_time and self.answer_repeats:
                    self.hil.send_datagram(self.last_answer)  # our answer was lost
        return samples

    def feed(self, msgs: list) -> HilSample | None:
        """The newest sample among ``msgs`` newer than the last one taken (None: none)."""
        samples = self.feed_all(msgs)
        return samples[-1] if samples else None

    def next(self, timeout: float, announce: bool) -> HilSample:
        """The next sample; with ``announce``, heartbeats tell the simulator where we are."""
        hello = None
        if announce:
            hello = self.hil.mav.heartbeat_encode(
                mavlink.MAV_TYPE_VTOL_QUADROTOR,
                mavlink.MAV_AUTOPILOT_PX4,
                mavlink.MAV_MODE_FLAG_HIL_ENABLED,
                0,
                mavlink.MAV_STATE_BOOT,
            )
        return self.hil.wait_for(self.feed, timeout, "HIL sample from the simulator", hello)

    def new_samples(self) -> list[HilSample]:
        """Real time: every sample that arrived since the last call, oldest first."""
        self.answer_repeats = False  # real time: every tick answers anyway
        return self.feed_all(self.hil.pending())


class GroundLink:
    """The supervisor link: telemetry out, commands in (each acknowledged to its sender)."""

    def __init__(self, ctx: ComponentContext, node: FlightNode) -> None:
        self.ctx = ctx
        self.node = node
        self.udp = MavlinkUdp(
            ctx.params.stack.system_id,
            COMPONENT_ID,
            bind=(ctx.host, ctx.ports.ground),
            only_peer=True,
            faults_out=link_faults(ctx.params.faults, "ground", "supervisor/firmware"),
            spin=lockstep_spin(ctx),
        )
        self.commands = 0
        self.sequence = CommandReceiver()  # the supervisor's commands, each executed once
        self.requests = CommandSender()  # the operator's requests, repeated until answered
        self._bundle = b""  # the last telemetry bundle (sent again while its answer is awaited)
        self.relay: Callable[[mavlink.MAVLink_message], None] | None = None
        self.heard = 0  # messages from the supervisor (its link's liveliness)
        self.ending = False  # the supervisor said its mission ended (HEARTBEAT POWEROFF)
        # True while a failsafe landing runs: the supervisor's flight commands are refused
        self.refuse_flight: Callable[[], bool] = lambda: False
        # the operator's power-generation requests go to the supervisor with the telemetry
        self.generation: SupervisorGeneration | None = None
        # the ground tools' sets of the supervisor's parameters go to it with the telemetry
        self.params_out: SupervisorParams | None = None
        if isinstance(node.fsw, FlightSoftware):
            self.generation = SupervisorGeneration(node.fsw, lambda: self.udp.peer is not None)
            self.params_out = SupervisorParams(lambda: self.udp.peer is not None)
        # the vehicle's tree in force (the ground-tool link's parameter server sets it)
        self.vehicle_params: Callable[[], Params] = lambda: node.params
        self._resync = False  # a supervisor that comes back gets the values set meanwhile

    def wait_for_supervisor(self, timeout: float) -> None:
        def connected(msgs: list) -> bool | None:
            self.handle(msgs)
            return True if self.udp.peer is not None else None

        self.udp.wait_for(connected, timeout, "supervisor on the ground port")

    def send_telemetry(self, time_usec: int) -> None:
        mav = self.udp.mav
        tm = self.node.ground_telemetry()
        new = [] if self.generation is None else list(self.generation.take_outbox())
        # the operator's requests, numbered, until the supervisor answers them
        requests = [
            mav.command_long_encode(0, 0, r.command, 0, *numbered_params(r, seq))
            for seq, r in self.requests.to_send(new)
        ]
        # the parameter sets waiting for the supervisor, in every bundle until it answers
        if self._resync and self.params_out is not None and self.udp.peer is not None:
            self.params_out.resync(differing(self.node.params, self.vehicle_params()))
            self._resync = False
        sets = [] if self.params_out is None else self.params_out.to_send()
        param_sets = [
            mav.param_set_encode(0, 0, e.param_id.encode(), encode_value(e, v), e.param_type)
            for e, v in sets
        ]
        self._bundle = self.udp.send(
            *telemetry_messages(mav, dataclasses.replace(tm, operator=())),
            *requests,
            *param_sets,
            mav.timesync_encode(0, time_usec * 1000),
        )

    def handle(self, msgs: list, time_usec: int | None = None) -> bool:
        """Handle ground messages; True when one is the supervisor's answer for ``time_usec``."""
        answered = False
        self.heard += len(msgs)
        for m in msgs:
            kind = m.get_type()
            if kind == "COMMAND_LONG":
                self._command(m)
            elif kind == "COMMAND_ACK" and self.generation is not None:
                # numbered: the first answer to a request counts, copies do not
                if m.result_param2 == 0 or self.requests.on_ack(m.result_param2, m.result):
                    self.generation.on_ack(m.command, m.result)
            elif kind in RELAYED:
                if kind == "NAMED_VALUE_FLOAT" and self.generation is not None:
                    self.generation.on_report(m.name, m.value)
                if self.relay is not None:
                    self.relay(m)
            elif kind == "PARAM_VALUE" and self.params_out is not None:
                self.params_out.on_value(m.param_id, m.param_value)  # the supervisor's answer
            elif kind == "HEARTBEAT" and m.system_status == mavlink.MAV_STATE_POWEROFF:
                self.ending = True  # the mission ended: the launcher stops us, no failsafe
            elif kind == "TIMESYNC" and m.tc1 != 0 and time_usec is not None:
                answered = answered or m.ts1 == time_usec * 1000
        return answered

    def _command(self, m) -> None:
        sysid = self.ctx.params.stack.system_id
        if m.target_system not in (0, sysid) or m.target_component not in (0, COMPONENT_ID):
            return
        seq = None
        if m.command != AWE_FLIGHT_COMMAND:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        else:
            params = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
            seq = sequence_of(params)
            repeat = self.sequence.check(seq)
            if repeat is not None:  # executed before: acknowledge again only
                result = repeat
            elif self.refuse_flight():  # the failsafe landing goes on
                result = mavlink.MAV_RESULT_DENIED
                self.sequence.done(seq, result)
            else:
                try:
                    result = self.node.command(command_from_params(params))
                except ValueError as exc:
                    self.ctx.log(f"command refused: {exc}")
                    result = mavlink.MAV_RESULT_DENIED
                self.sequence.done(seq, result)
                self.commands += 1
        # result_param2 = the command's sequence number (0: unnumbered)
        self.udp.send(
            self.udp.mav.command_ack_encode(
                m.command, result, 0, seq or 0, m.get_srcSystem(), m.get_srcComponent()
            )
        )

    def forget_supervisor(self) -> None:
        """The supervisor is lost: the next one to write (a restart, from a new port) is it."""
        self.udp.peer = None
        self.sequence.last_executed = 0  # a restarted supervisor numbers its commands from 1
        if self.params_out is not None:
            self.params_out.abandon()  # the tools get the old values back
            self._resync = True

    def wait_answer(self, time_usec: int, timeout: float) -> None:
        """Handle the supervisor's commands until it has answered the bundle of ``time_usec``."""
        self.udp.wait_for(
            lambda msgs: True if self.handle(msgs, time_usec) else None,
            timeout,
            f"supervisor answer for t = {time_usec} us",
            resend=self._bundle,
        )


@contextlib.contextmanager
def _command_counters(ctx: ComponentContext, sequence: CommandReceiver) -> Iterator[None]:
    """On the way out, log how many supervisor commands were executed and how many copies were
    only acknowledged again (a lossy link, docs/links.md)."""
    try:
        yield
    finally:
        ctx.log(
            f"supervisor commands: {sequence.executed} executed, "
            f"{sequence.repeats} repeats acknowledged only"
        )


class Failsafes:
    """The link failsafes wired to the process: the monitors fed from the links, the actions
    applied to the flight software, each step's STATUSTEXT sent to the ground tools."""

    def __init__(
        self, ctx: ComponentContext, node: FlightNode, ground: GroundLink, tools: GroundToolLink
    ) -> None:
        self.ctx, self.node, self.ground, self.tools = ctx, node, ground, tools
        self.logic = LinkFailsafe(ctx.params.failsafe)
        ground.refuse_flight = lambda: self.logic.landing
        self._heard = 0
        self._received = 0
        self._forgotten = False

    def supervisor_lost(self) -> None:
        """A lockstep wait for the supervisor's answer gave up. What it handled meanwhile (e.g.
        the answer to a bundle sent again, repeated by a supervisor that has died since) is no
        sign of life after it: only a message from now on undoes the loss."""
        self._heard = self.ground.heard
        self.logic.supervisor.declare_lost()

    def step(self, t: float) -> bool:
        """Feed the monitors, act; True once the failsafe landing is done (the run's end)."""
        logic, ground, fsw = self.logic, self.ground, self.node.fsw
        if ground.ending:  # the supervisor said goodbye: the launcher ends the run
            return False
        if ground.heard != self._heard:
            self._heard = ground.heard
            logic.supervisor.heard(t, time.monotonic())  # silence counts on both clocks
            self._forgotten = False
        if self.tools.received != self._received:
            self._received = self.tools.received
            logic.ground.heard(time.monotonic())
        if logic.supervisor.lost(t, time.monotonic()) and not self._forgotten:
            ground.forget_supervisor()
            self._forgotten = True
        if not isinstance(fsw, FlightSoftware) or self.node.state is None:
            return False
        generation = ground.generation
        out = logic.update(
            t, time.monotonic(), view_of(fsw, generation is not None and generation.running)
        )
        stop = None if generation is None else generation.stop
        apply_actions(out.actions, fsw, self.node.state, stop)
        for text in out.messages:
            self.ctx.log(f"failsafe at t = {t:.3f} s: {text}")
            self.tools.status(text, mavlink.MAV_SEVERITY_WARNING)
        return logic.supervisor_done(t)


def run_firmware(ctx: ComponentContext) -> None:
    params, s = ctx.params, ctx.schedule
    st = params.stack
    node = FlightNode(params)
    hil = MavlinkUdp(
        st.system_id, COMPONENT_ID, peer=(ctx.host, ctx.ports.hil), only_peer=True,
        faults_out=link_faults(params.faults, "hil", "hil/firmware"), spin=lockstep_spin(ctx),
    )  # fmt: skip
    receiver = HilReceiver(hil)
    ground = GroundLink(ctx, node)
    key = None
    if st.signing_key_file:  # checked by the command line: a bad file ends it with one line
        key_file = Path(st.signing_key_file)
        key = read_key(key_file)
        ctx.log(f"MAVLink signing on the ground-tool links, key from {key_file}")
        if loose_permissions(key_file):
            ctx.log(f"warning: {key_file} is readable by others (chmod 600 it)")
    tools = GroundToolLink(
        node, ctx.host, (ctx.ports.gcs, ctx.ports.api), st.system_id, COMPONENT_ID,
        ctx.out / "ground.tlog", ground.generation, key, params.faults, ground.params_out,
    )  # fmt: skip
    ground.relay = tools.relay
    if tools.param_server is not None:
        server = tools.param_server
        ground.vehicle_params = lambda: server.params
    failsafes = Failsafes(ctx, node, ground, tools)
    links = {
        "hil": hil,
        "supervisor": ground.udp,
        "gcs": tools.endpoints[0],
        "api": tools.endpoints[1],
    }
    with (
        TimeSeriesLog(
            ctx.out / "flight.csv", FLIGHT_COLUMNS, per_second(params.simulation.log_rate)
        ) as log,
        contextlib.closing(tools),
        link_counters(ctx, links),
        signing_report(tools, ctx.log),
        _command_counters(ctx, ground.sequence),
    ):
        ground.wait_for_supervisor(st.startup_timeout)
        sample = receiver.next(st.startup_timeout, announce=True)
        ctx.log("simulator and supervisor connected")
        if ctx.realtime:
            _realtime_loop(ctx, node, receiver, ground, tools, log, sample, failsafes)
            return
        timeout = st.startup_timeout
        # lockstep: the longest wall-clock wait for the supervisor's answer before it is lost
        answer_timeout = min(st.lockstep_timeout, params.failsafe.supervisor_timeout)
        first_answer = True
        asked: int | None = None  # time stamp of the telemetry bundle not yet answered
        while True:
            node.receive(sample)
            if asked is not None:  # the last mission instant's commands apply now
                try:
                    ground.wait_answer(asked, timeout if first_answer else answer_timeout)
                except LinkTimeoutError:
                    if first_answer:
                        raise
                    if ground.ending:  # the mission ended: wait to be stopped, as before
                        ground.wait_answer(asked, st.lockstep_timeout)
                    failsafes.supervisor_lost()
                first_answer = False
                asked = None
            elif ground.udp.peer is None and (msgs := ground.udp.pending()):
                ground.handle(msgs)  # the supervisor was lost: a restarted one announces itself
            if failsafes.step(sample.time_usec * 1e-6):
                log.write(node.log_row())
                ctx.log("failsafe landing done, the supervisor still silent: exiting")
                return
            k = s.step_of(sample.time_usec)
            if k % s.mission == 0 and ground.udp.peer is not None:
                ground.send_telemetry(sample.time_usec)
                asked = sample.time_usec
            receiver.answer(hil.send(actuator_message(hil.mav, node.step(), lockstep=True)))
            tools.update(sample.time_usec)  # while the simulator integrates
            if k % s.log == 0:
                log.write(node.log_row())
            timeout = st.lockstep_timeout
            sample = receiver.next(timeout, announce=False)


def _realtime_loop(ctx, node, receiver, ground, tools, log, sample, failsafes) -> None:
    """Fixed-rate scheduler on the wall clock (absolute deadlines, so errors do not accumulate).

    The controllers step once per sample, as in lockstep, so that their time is simulated time
    (PX4's controllers run on sensor updates the same way). A tick that finds no new sample sends
    the last command again; one that finds several (it ran late) steps on each in turn and sends
    the newest's command. Stepping on a sample already used instead (the jitter between the two
    clocks) fed the controllers' finite differences and integrators a time that was not the
    plant's: in real time the rotor speed commands jumped from step to step (rotor power in
    traction 0.24-2.4 kW against 0.32 kW in lockstep). After a stall of more than a period the
    missed ticks are skipped, not run in a burst."""
    s = ctx.schedule
    period = 1.0 / ctx.params.control.rate_hz / ctx.speed
    spin = min(SPIN_WINDOW, SPIN_SHARE * period)  # s of each period spun instead of slept
    ticks_per_mission = s.mission // s.fsw
    ticks_per_log = s.log // s.fsw
    sensor_timeout_ticks = round(SENSOR_TIMEOUT / period)
    held = 0  # ticks without a new sample (the last command sent again)
    caught_up = 0  # steps on samples that were not the newest of their tick
    stale = 0  # ticks since the last new sample (0: this tick's sample is not stepped on yet)
    skipped = 0  # ticks missed in a stall and not run
    command = b""  # the datagram of the last actuator command
    node.receive(sample)
    with TimeSeriesLog(ctx.out / "flight_timing.csv", ("tick", "wall_s", "period_s")) as timing:
        start = time.monotonic()
        last = start
        tick = 0
        try:
            while True:
                if samples := receiver.new_samples():
                    for late in samples[:-1]:  # the tick ran late: one step per sample
                        node.receive(late)
                        node.step()
                    caught_up += len(samples) - 1
                    sample, stale = samples[-1], 0
                    node.receive(sample)
                if msgs := ground.udp.pending():
                    ground.handle(msgs)
                if failsafes.step(sample.time_usec * 1e-6):
                    log.write(node.log_row())
                    ctx.log("failsafe landing done, the supervisor still silent: exiting")
                    return
                if tick % ticks_per_mission == 0:
                    ground.send_telemetry(sample.time_usec)
                if stale == 0:
                    command = receiver.hil.send(
                        actuator_message(receiver.hil.mav, node.step(), lockstep=False)
                    )
                else:
                    receiver.hil.send_datagram(command)
                    held += 1
                stale += 1
                tools.sensors_ok = stale <= sensor_timeout_ticks
                tools.update(sample.time_usec)
                if tick % ticks_per_log == 0:
                    log.write(node.log_row())
                tick += 1
                deadline = start + tick * period
                if (behind := time.monotonic() - deadline) > period:
                    # stalled (starved, stopped): skip the ticks missed rather than run them in a
                    # burst on one old sample
                    missed = int(behind / period)
                    tick, skipped = tick + missed, skipped + missed
                    deadline += missed * period
                while (left := deadline - time.monotonic()) > 0:
                    if left > spin:
                        time.sleep(left - spin)  # sleep most of it, spin the rest
                now = time.monotonic()
                timing.write((tick, now - start, now - last))
                last = now
        finally:
            ctx.log(f"real time: {held} of {tick} ticks held the last command (no new sample), "
                    f"{caught_up} steps caught up on late ticks, {skipped} ticks skipped in "
                    "stalls")  # fmt: skip
