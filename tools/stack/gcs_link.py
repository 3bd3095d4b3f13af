"""The vehicle's link to ground tools (QGroundControl, MAVProxy, MAVSDK, pymavlink), PX4 style: the
flight-software process sends its telemetry streams to ``stack.gcs_port`` (ground stations listen
on 14550) and ``stack.api_port`` (APIs on 14540), plus the instance, and answers whoever writes
back. Every message in and out is written to ``ground.tlog`` in the run folder.

Served: the streams below (rates in simulated time, SET_MESSAGE_INTERVAL changes them),
REQUEST_MESSAGE (AUTOPILOT_VERSION, HOME_POSITION and any streamed message), GET_HOME_POSITION,
PING, AVAILABLE_MODES (the mode names, AWE phases included: MAVLink's standard-modes protocol),
and through :class:`firmware_py.commander.Commander` arm/disarm, take-off, land, return, the PX4
modes Takeoff, Hold, Land, Return and Mission (DO_SET_MODE and SET_MODE) and the operator's
power-generation commands, each refusal with a STATUSTEXT saying why. The mission protocol
(:mod:`firmware_py.mission_protocol`), Mission mode (:mod:`firmware_py.mission_runner`) and the
parameters (:mod:`links.param_server`, owners in :mod:`firmware_py.param_policy`) are pure objects:
this link only passes them the messages and sends what they answer. Every other command is
acknowledged UNSUPPORTED, so a tool does not wait for its timeout.

With a signing key (``stack.signing_key_file``, :mod:`links.signing`) both links sign what they
send and refuse every frame without a good signature: the refusals are counted in SYS_STATUS
(``errors_comm`` with the other bad frames, ``errors_count1`` alone), reported by a STATUSTEXT at
most every SIGNING_REPORT_PERIOD s, and logged at exit.
"""

from __future__ import annotations

import contextlib
import math
import struct
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import BinaryIO

from pymavlink.dialects.v20 import common as mavlink
from pymavlink.dialects.v20 import development

from awe_core.params import Faults
from awe_core.rotor_geometry import RPM_TO_RAD_S
from firmware_py.commander import Commander
from firmware_py.flight_node import FlightNode
from firmware_py.flight_software import FlightSoftware
from firmware_py.generation import GenerationControl
from firmware_py.mission_protocol import MissionPlan, MissionProtocol
from firmware_py.mission_runner import MissionRunner, leaves_mission
from firmware_py.param_forwarding import SupervisorParams
from firmware_py.param_policy import vehicle_param_server
from groundstation.supervisor import Phase
from links.ground import (
    PX4_MISSION,
    available_modes,
    command_int_params,
    euler_frd,
    extended_sys_state,
    home_position,
    phase_custom_mode,
    px4_custom_mode,
    split_custom_mode,
    tool_custom_mode,
    vehicle_heartbeat,
)
from links.param_server import PARAM_MESSAGES
from links.signing import enable_signing, keep_timestamp_current, signing_counts
from links.status_text import StatusTextAssembler, StatusTextChunker
from tools.stack.mavlink_udp import MavlinkUdp, link_faults

#: Default stream rates [Hz of simulated time] (PX4's GCS-link defaults, attitude a little faster).
DEFAULT_RATES = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "ATTITUDE": 20.0,
    "ATTITUDE_QUATERNION": 20.0,
    "GLOBAL_POSITION_INT": 10.0,
    "LOCAL_POSITION_NED": 10.0,
    "GPS_RAW_INT": 1.0,
    "VFR_HUD": 4.0,
    "HOME_POSITION": 0.5,
    "BATTERY_STATUS": 0.5,
    "CURRENT_MODE": 1.0,
    "AVAILABLE_MODES_MONITOR": 0.2,
    "MISSION_CURRENT": 1.0,  # and at once when it changes
}
#: The mission protocol's messages, for :class:`MissionProtocol`.
MISSION_MESSAGES = frozenset(
    ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
     "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_CLEAR_ALL",
     "MISSION_SET_CURRENT")
)  # fmt: skip
MSG_ID = {name: getattr(development, f"MAVLINK_MSG_ID_{name}") for name in DEFAULT_RATES}
NAME_OF_ID = {i: name for name, i in MSG_ID.items()}
#: Sensors present, enabled and healthy (SYS_STATUS): IMU, magnetometer, pressures, GPS, motors,
#: attitude and position estimates, and the pre-arm check bit MAVSDK reads for "armable".
SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
#: Healthy only while HIL samples come (SYS_STATUS health without these when they stop).
SAMPLED = SENSORS & ~mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
)
FLIGHT_SW_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 0  # 0.1.0, development
#: SET_MESSAGE_INTERVAL bounds [us]: at most 50 Hz (of simulated time), at least once in 1000 s.
MIN_INTERVAL_US, MAX_INTERVAL_US = 20_000, 1e9
#: The supervisor's NAMED_VALUE_FLOAT values reach the tools at 5 Hz (it sends them at 25 Hz).
NAMED_VALUE_PERIOD_MS = 200
#: The modes the tools can name (MAVLink standard-modes protocol: AVAILABLE_MODES, CURRENT_MODE).
MODES = available_modes({int(p): p.name for p in Phase})
#: Signing on: at most one STATUSTEXT about refused frames in this many s of wall time.
SIGNING_REPORT_PERIOD = 5.0


class TlogWriter:
    """A .tlog: each frame led by its wall-clock time in µs (big-endian uint64), as pymavlink's
    ``mavutil.mavlink_connection("x.tlog")`` reads it."""

    def __init__(self, path: Path, flush_every: float = 0.5) -> None:
        self._file: BinaryIO = path.open("wb")
        self._flush_every = flush_every  # s of wall time: a crash loses at most this much
        self._flushed = time.monotonic()

    def write(self, frame: bytes) -> None:
        self._file.write(struct.pack(">Q", int(time.time() * 1e6)) + frame)
        now = time.monotonic()
        if now - self._flushed > self._flush_every:
            self._file.flush()
            self._flushed = now

    def close(self) -> None:
        self._file.close()


class GroundToolLink:
    def __init__(self, node: FlightNode, host: str, ports: tuple[int, int], system_id: int,
                 component_id: int, tlog: Path,
                 generation: GenerationControl | None = None,
                 signing_key: bytes | None = None,
                 faults: Faults | None = None,
                 forwarding: SupervisorParams | None = None) -> None:  # fmt: skip
        """``generation``: the vehicle's handle on the supervisor's power generation (None: the
        generation item, and Mission mode with one, are refused). ``forwarding``: the parameter
        sets that go on to the supervisor (None: its parameters are read-only). ``signing_key``: sign and
        check every frame with this 32-byte key (None: no signing). ``faults``: the injected
        ground-link faults, on both directions of each link (the tools' end is not ours)."""
        self.node = node
        self.endpoints = [
            MavlinkUdp(
                system_id, component_id, peer=(host, port),
                faults_out=None if faults is None else link_faults(faults, "ground", f"{n}/vehicle"),
                faults_in=None if faults is None else link_faults(faults, "ground", f"{n}/tools"),
            )
            for n, port in zip(("gcs", "api"), ports, strict=True)
        ]  # fmt: skip
        self.signing = signing_key is not None
        if signing_key is not None:
            for link_id, ep in enumerate(self.endpoints):  # one link id per link (the spec)
                enable_signing(ep.mav, signing_key, link_id, time.time())
        self._refusals_reported = 0
        self._refusals_due = 0.0  # wall time [s, monotonic] of the next possible report
        self.system_id = system_id
        self.component_id = component_id
        self.tlog = TlogWriter(tlog)
        # the tlog holds what the ground-station link sent (the API link sends the same) and
        # everything either link received
        self.endpoints[0].tap_sent = self.tlog.write
        for ep in self.endpoints:
            ep.tap_received = self.tlog.write
        self.intervals = {name: round(1e6 / rate) for name, rate in DEFAULT_RATES.items()}
        self._due = dict.fromkeys(DEFAULT_RATES, 0)
        self.received = 0
        #: HIL samples are coming (the process says): SYS_STATUS health and the pre-arm check
        self.sensors_ok = True
        self._sensors_shown = True
        fsw = node.fsw
        self.generation = generation
        self.commander = None
        if isinstance(fsw, FlightSoftware):
            self.commander = Commander(node.params, fsw, generation)
        self.param_server = (
            None if self.commander is None
            else vehicle_param_server(node.params, fsw, system_id, component_id, forwarding)
        )  # fmt: skip
        self.forwarding = forwarding
        self.plan = MissionPlan()
        self.missions = MissionProtocol(
            self.plan, system_id, component_id, generation_available=generation is not None
        )
        # one numbering of long STATUSTEXT for everything the vehicle says (a tool puts chunks
        # together by sender and id)
        self.texts = StatusTextChunker()
        self.missions.texts = self.texts
        if self.param_server is not None:
            self.param_server.texts = self.texts
        self._heard_texts = StatusTextAssembler()  # the supervisor's, put together to relay
        self.runner: MissionRunner | None = None
        if self.commander is not None:
            self.runner = MissionRunner(self.commander, self.plan, generation)
            self.commander.mission = self.runner
        self._shown: tuple | None = None  # (armed, custom mode) of the last HEARTBEAT
        self._mission_shown: tuple | None = None  # the last MISSION_CURRENT's fields
        self._said: list[tuple[str, int]] = []  # STATUSTEXT to send after the COMMAND_ACK
        self._after_ack: list[mavlink.MAVLink_message] = []  # replies that follow the ACK
        self._named_due: dict[str, int] = {}  # NAMED_VALUE_FLOAT name -> next time [ms] to relay
        # to pass on at the next update(): NAMED_VALUE_FLOAT, and (text, severity) to say
        self._relayed: list[mavlink.MAVLink_message | tuple[str, int]] = []

    # --- streams ----------------------------------------------------------------------------

    def update(self, time_usec: int) -> None:
        """Step the commander, send every stream that is due (a HEARTBEAT at once when the armed
        state or the mode changed), then handle what the tools sent."""
        if self.sensors_ok != self._sensors_shown:  # at once: a tool shows "not ready" / ready
            self._sensors_shown = self.sensors_ok
            self._due["SYS_STATUS"] = 0
            if self.sensors_ok:
                self.status("Sensors back: HIL samples again")
            else:
                self.status("Sensors lost: no HIL sample", mavlink.MAV_SEVERITY_WARNING)
        if self.commander is not None and self.node.state is not None:
            self.commander.sensors_ok = self.sensors_ok
            text = self.commander.step(self.node.state)
            if text:
                self.status(text)
        if self.runner is not None and self.node.state is not None:
            out = self.runner.step(self.node.state)
            for seq in out.reached:
                self._broadcast(mavlink.MAVLink_mission_item_reached_message(seq))
            for text, severity in out.said:
                self.status(text, severity)
        self._send_mission(self.missions.update(time.monotonic()))
        self._settle_params()
        shown = (bool(getattr(self.node.fsw, "armed", False)), self.custom_mode())
        if shown != self._shown:
            self._due["HEARTBEAT"] = 0
            self._due["CURRENT_MODE"] = 0
            self._shown = shown
        p = self.plan
        mission_shown = (p.current, len(p.items), p.state, p.mode_active)
        if mission_shown != self._mission_shown:
            self._due["MISSION_CURRENT"] = 0
            self._mission_shown = mission_shown
        if self._relayed:
            self._send_relayed()
        msgs = []
        for name, interval in self.intervals.items():
            if interval > 0 and time_usec >= self._due[name]:
                msgs.append(self.message(name))
                self._due[name] = time_usec + interval
        if msgs:
            self._broadcast(*msgs)
        for ep in self.endpoints:
            for m in ep.pending():
                self._handle(ep, m)
        if self.signing:
            self._signing_upkeep()

    def _settle_params(self) -> None:
        """The supervisor's answers to forwarded parameter sets: the PARAM_VALUE to every tool."""
        if self.forwarding is None or self.param_server is None:
            return
        server, writer = self.param_server, self.param_server.writer
        for settled in self.forwarding.take_settled():
            replies = server.settle(
                settled.entry, settled.value, lambda p, s=settled: writer.settle(s, p)
            )
            self._broadcast(*replies)
            if self.commander is not None:  # its NaN take-off height (supervisor's parameter)
                self.commander.takeoff_height = server.params.supervisor.takeoff_altitude

    # --- signing ----------------------------------------------------------------------------

    def signing_refused(self) -> int:
        """Frames refused for want of a good signature, on both links (0 without signing)."""
        if not self.signing:
            return 0
        return sum(signing_counts(ep.mav).refused for ep in self.endpoints)

    def signing_summary(self) -> str | None:
        """One line for the exit log: each link's refusals (None without signing)."""
        if not self.signing:
            return None
        parts = []
        for name, ep in zip(("gcs", "api"), self.endpoints, strict=False):
            c = signing_counts(ep.mav)
            parts.append(f"{name} {c.unsigned} unsigned {c.bad_signature} bad signature")
        return "signing: " + ", ".join(parts)

    def _signing_upkeep(self) -> None:
        """Keep the timestamps on the clock, and say (rate-limited) that frames were refused."""
        for ep in self.endpoints:
            keep_timestamp_current(ep.mav, time.time())
        now = time.monotonic()
        refused = self.signing_refused()
        if refused > self._refusals_reported and now >= self._refusals_due:
            self.status(
                f"Signing: {refused - self._refusals_reported} unsigned/bad refused",
                mavlink.MAV_SEVERITY_WARNING,
            )
            self._refusals_reported = refused
            self._refusals_due = now + SIGNING_REPORT_PERIOD

    def custom_mode(self) -> int:
        """The mode the tools see: the supervisor's phase while a power generation runs, else
        PX4's AUTO.MISSION while Mission mode flies the uploaded mission, else Takeoff or Return
        while the user's request flies, else the flight mode
        (links.ground.tool_custom_mode: each shown as a PX4 mode the tools can name)."""
        phase = None if self.generation is None else self.generation.phase
        if phase is not None:
            return phase_custom_mode(phase)
        if self.plan.mode_active:
            return px4_custom_mode(*PX4_MISSION)
        asked = None if self.commander is None else self.commander.shown_mode()
        if asked is not None:  # Takeoff while it climbs, Return until it lands
            return px4_custom_mode(*asked)
        return tool_custom_mode(self.node.telemetry.mode)

    def message(self, name: str) -> mavlink.MAVLink_message:
        """The message ``name`` now (any of DEFAULT_RATES and AUTOPILOT_VERSION)."""
        node = self.node
        s, tm, fsw = node.sample, node.telemetry, node.fsw
        assert s is not None and node.state is not None
        mav = self.endpoints[0].mav
        ms = s.time_usec // 1000
        armed = bool(getattr(fsw, "armed", False))
        landed = bool(getattr(fsw, "landed", True))
        x, y, z = node.state.position.tolist()
        vx, vy, vz = node.state.velocity.tolist()
        heading = math.degrees(math.atan2(-vy, vx)) % 360.0
        if name == "HEARTBEAT":
            return vehicle_heartbeat(mav, tm.mode, armed, self.custom_mode())
        if name == "CURRENT_MODE":
            mode = self.custom_mode()
            standard = next((m.standard_mode for m in MODES if m.custom_mode == mode), 0)
            return development.MAVLink_current_mode_message(standard, mode, mode)
        if name == "AVAILABLE_MODES_MONITOR":
            return development.MAVLink_available_modes_monitor_message(1)  # the list never changes
        if name == "MISSION_CURRENT":
            return self.missions.mission_current()
        if name == "SYS_STATUS":
            # errors_comm: frames from the tools that did not parse (bad CRC, garbage)
            # errors_count1: of those, the frames refused for want of a good signature
            errors = min(65535, sum(ep.rejected for ep in self.endpoints))
            unsigned = min(65535, self.signing_refused())
            health = SENSORS if self.sensors_ok else SENSORS & ~SAMPLED
            return mav.sys_status_encode(
                SENSORS, SENSORS, health, 0, 65535, -1, -1, 0, errors, unsigned, 0, 0, 0
            )
        if name == "EXTENDED_SYS_STATE":
            return extended_sys_state(mav, tm.mode, landed)
        if name == "ATTITUDE":
            return mav.attitude_encode(
                ms, *euler_frd(s.attitude_quaternion), s.rollspeed, s.pitchspeed, s.yawspeed
            )
        if name == "ATTITUDE_QUATERNION":
            return mav.attitude_quaternion_encode(
                ms, *s.attitude_quaternion, s.rollspeed, s.pitchspeed, s.yawspeed, [0.0] * 4
            )
        if name == "GLOBAL_POSITION_INT":
            return mav.global_position_int_encode(
                ms, s.lat, s.lon, s.alt, round(z * 1000), s.vx, s.vy, s.vz, round(heading * 100)
            )
        if name == "LOCAL_POSITION_NED":
            return mav.local_position_ned_encode(ms, x, -y, -z, vx, -vy, -vz)
        if name == "GPS_RAW_INT":
            vel = round(math.hypot(s.vx, s.vy))
            return mav.gps_raw_int_encode(
                s.time_usec, 3, s.lat, s.lon, s.alt, 80, 120, vel, round(heading * 100), 12
            )
        if name == "VFR_HUD":
            throttle = round(100.0 * max(tm.rotor_speeds.tolist(), default=0.0) / _max_speed(node))
            return mav.vfr_hud_encode(
                node.state.airspeed, math.hypot(vx, vy), round(heading), throttle, z, vz
            )
        if name == "HOME_POSITION":
            return home_position(mav, s.time_usec)
        if name == "BATTERY_STATUS":
            # powered through the tether in the paper's set-up: no battery model, values unknown
            return mav.battery_status_encode(
                0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_UNKNOWN, 32767,
                [65535] * 10, -1, -1, -1, -1,
            )  # fmt: skip
        if name == "AUTOPILOT_VERSION":
            return mav.autopilot_version_encode(
                CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
                self.system_id,
            )  # fmt: skip
        raise KeyError(name)

    # --- requests ---------------------------------------------------------------------------

    def relay(self, m: mavlink.MAVLink_message) -> None:
        """Pass a supervisor's STATUSTEXT or NAMED_VALUE_FLOAT on to every tool, as ours (each
        named value at most every NAMED_VALUE_PERIOD_MS of simulated time)."""
        kind = m.get_type()
        if kind == "NAMED_VALUE_FLOAT":
            due = self._named_due.get(m.name, 0)
            if m.time_boot_ms < due:
                return
            self._named_due[m.name] = m.time_boot_ms + NAMED_VALUE_PERIOD_MS
        # sent by update(), all in one datagram per tool: relay() runs while the lockstep loop
        # waits for the supervisor, update() after the step, while the simulator integrates
        if kind != "STATUSTEXT":
            self._relayed.append(m)
        elif (text := self._heard_texts.feed(m)) is not None:  # a long text: all its chunks
            self._relayed.append((text, m.severity))

    def _send_relayed(self) -> None:
        msgs = []
        for m in self._relayed:
            if isinstance(m, tuple):
                msgs += self.texts.messages(*m)
            else:
                name = m.name.encode()
                msgs.append(
                    mavlink.MAVLink_named_value_float_message(m.time_boot_ms, name, m.value)
                )
        self._broadcast(*msgs)
        self._relayed.clear()

    def _broadcast(self, *msgs: mavlink.MAVLink_message) -> None:
        """Send ``msgs`` to every tool (one datagram per link)."""
        for ep in self.endpoints:
            ep.send(*msgs)

    def _send_mission(self, out: list) -> None:
        """Send the mission protocol's replies (channel None: to every tool)."""
        for channel, m in out:
            if channel is None:
                self._broadcast(m)
            else:
                channel.send(m)

    def status(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT to every tool (a text of more than 50 characters in chunks)."""
        self._broadcast(*self.texts.messages(text, severity))

    def _handle(self, ep: MavlinkUdp, m: mavlink.MAVLink_message) -> None:
        self.received += 1
        kind = m.get_type()
        if kind in MISSION_MESSAGES:
            self._send_mission(self.missions.handle(m, ep, time.monotonic()))
        elif kind == "SET_MODE" and m.target_system == self.system_id:
            if self.commander is not None and self.node.state is not None:
                main, sub, tag = split_custom_mode(m.custom_mode)
                mode = (main, sub)
                answer = self.commander.set_mode(main, sub, self.node.state, tag)
                if answer[0] == mavlink.MAV_RESULT_ACCEPTED and mode != PX4_MISSION:
                    self._leave_mission()
                # as PX4: the message is answered as the command DO_SET_MODE, to its sender
                ep.send(
                    ep.mav.command_ack_encode(
                        mavlink.MAV_CMD_DO_SET_MODE,
                        answer[0],
                        0,
                        0,
                        m.get_srcSystem(),
                        m.get_srcComponent(),
                    )
                )
                self._say(*answer)
                self._flush_said()
        elif kind in PARAM_MESSAGES and self.param_server is not None:
            if replies := self.param_server.handle(m):
                self._broadcast(*replies)  # every tool sees the new value
        elif kind == "SETUP_SIGNING" and m.target_system == self.system_id:
            # the key comes from the vehicle's key file only: a tool cannot set or remove it
            ep.send(ep.mav.statustext_encode(
                mavlink.MAV_SEVERITY_WARNING, b"Signing: key set by stack.signing_key_file only"
            ))  # fmt: skip
        elif kind == "PING" and m.target_system == 0:
            ep.send(ep.mav.ping_encode(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent()))
        elif kind in ("COMMAND_LONG", "COMMAND_INT") and self._for_us(m):
            if kind == "COMMAND_INT":
                params = command_int_params(m)
            else:
                params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
            result, reply = self._command(m.command, params)
            ep.send(
                ep.mav.command_ack_encode(
                    m.command, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
                )
            )
            if reply is not None:
                ep.send(self.message(reply))
            if self._after_ack:
                ep.send(*self._after_ack)
                self._after_ack.clear()
            self._flush_said()

    def _leave_mission(self) -> None:
        """Another mode or flight request was accepted: Mission mode pauses."""
        if self.runner is not None and self.runner.active:
            self.runner.leave()
            self._said.append(("Mission paused", mavlink.MAV_SEVERITY_INFO))

    def _for_us(self, m: mavlink.MAVLink_message) -> bool:
        return m.target_system in (0, self.system_id) and m.target_component in (
            0,
            self.component_id,
        )

    def _say(self, result: int, text: str | None) -> None:
        """Keep the commander's words for after the acknowledgement."""
        if text:
            ok = result == mavlink.MAV_RESULT_ACCEPTED
            self._said.append(
                (text, mavlink.MAV_SEVERITY_INFO if ok else mavlink.MAV_SEVERITY_WARNING)
            )

    def _flush_said(self) -> None:
        for text, severity in self._said:
            self.status(text, severity)
        self._said.clear()

    def _command(self, command: int, p: tuple) -> tuple[int, str | None]:
        """(MAV_RESULT, name of a message to send after the ACK)."""
        if self.commander is not None and self.node.state is not None:
            answer = self.commander.command(command, p, self.node.state)
            if answer is not None:
                if answer[0] == mavlink.MAV_RESULT_ACCEPTED and leaves_mission(command, p):
                    self._leave_mission()
                self._say(*answer)
                return answer[0], None
        if command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            answer = self.missions.set_current_command(p)
            self._say(*answer)
            return answer[0], None
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(p[0]) if math.isfinite(p[0]) else -1
            if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                return mavlink.MAV_RESULT_ACCEPTED, "AUTOPILOT_VERSION"
            if msg_id == development.MAVLINK_MSG_ID_AVAILABLE_MODES:
                index = int(p[1]) if math.isfinite(p[1]) else -1
                if not 0 <= index <= len(MODES):
                    return mavlink.MAV_RESULT_DENIED, None
                self._after_ack += self._modes(index)
                return mavlink.MAV_RESULT_ACCEPTED, None
            if msg_id in NAME_OF_ID:
                return mavlink.MAV_RESULT_ACCEPTED, NAME_OF_ID[msg_id]
            return mavlink.MAV_RESULT_UNSUPPORTED, None
        if command == mavlink.MAV_CMD_GET_HOME_POSITION:
            return mavlink.MAV_RESULT_ACCEPTED, "HOME_POSITION"
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msg_id = int(p[0]) if math.isfinite(p[0]) else -1
            name = NAME_OF_ID.get(msg_id)
            if name is None or not math.isfinite(p[1]):
                return mavlink.MAV_RESULT_UNSUPPORTED, None
            interval = p[1]
            if interval == 0:
                self.intervals[name] = round(1e6 / DEFAULT_RATES[name])
            elif interval == -1:
                self.intervals[name] = 0  # disabled
            elif MIN_INTERVAL_US <= interval <= MAX_INTERVAL_US:
                self.intervals[name] = round(interval)
            else:
                self._say(
                    mavlink.MAV_RESULT_DENIED, f"interval: {MIN_INTERVAL_US}..1e9 us, -1 or 0"
                )
                return mavlink.MAV_RESULT_DENIED, None
            self._due[name] = 0
            return mavlink.MAV_RESULT_ACCEPTED, None
        return mavlink.MAV_RESULT_UNSUPPORTED, None

    def _modes(self, index: int) -> list[mavlink.MAVLink_message]:
        """AVAILABLE_MODES: every mode (``index`` 0) or the one of 1-based ``index``."""
        chosen = range(len(MODES)) if index == 0 else [index - 1]
        msgs = []
        for i in chosen:
            m = MODES[i]
            props = 0 if m.selectable else development.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
            msgs.append(
                development.MAVLink_available_modes_message(
                    len(MODES), i + 1, m.standard_mode, m.custom_mode, props, m.name.encode()
                )
            )
        return msgs

    def close(self) -> None:
        self.tlog.close()
        for ep in self.endpoints:
            ep.close()


@contextlib.contextmanager
def signing_report(link: GroundToolLink, log: Callable[[str], None]) -> Iterator[None]:
    """On the way out (also when stopped), log what signing refused on each link."""
    try:
        yield
    finally:
        if line := link.signing_summary():
            log(line)


def _max_speed(node: FlightNode) -> float:
    return node.params.propellers.max_speed * RPM_TO_RAD_S
