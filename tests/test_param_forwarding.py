"""Forwarding a ground tool's set of a supervisor or winch parameter, without processes: the
vehicle's server and forwarder (firmware_py/param_forwarding.py), the supervisor's copy
(groundstation/param_owner.py) and its mission, the Zenoh record and the winch controller. The
frames between them are packed and parsed by pymavlink as over the links."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import pytest
from pymavlink.dialects.v20 import common as mavlink

from awe_core.params import ConfigError, Params
from firmware_py.flight_software import FlightSoftware
from firmware_py.modes import FlightMode
from firmware_py.param_forwarding import LOST, NOT_CONNECTED, SupervisorParams, differing
from firmware_py.param_policy import vehicle_param_server
from groundstation.param_owner import AT_NEXT_WINCH_MODE, GroundParams
from groundstation.supervisor import Phase, WinchMode, target_position
from groundstation.winch_node import WinchNode
from links.ground import Action
from links.param_names import BY_ID, INT32, REAL32, decode_value, encode_value
from links.winch import WINCH_PARAM_FIELDS, WinchParams, WinchSetpoint
from tests.test_param_protocol import GCS, ask, int_bits, param_set, wire
from tests.test_supervisor import drive_to, exit_fields, make_inputs
from tools.missions.mission import HoldMission
from tools.missions.operator import OperatorMission
from tools.missions.pumping import AT_NEXT_PHASE, PumpingMission


class Link:
    """The vehicle's server and forwarder, with a supervisor that may be connected."""

    def __init__(self, connected: bool = True) -> None:
        self.connected = connected
        self.params = Params()
        self.fsw = FlightSoftware(self.params)
        self.forwarding = SupervisorParams(lambda: self.connected)
        self.server = vehicle_param_server(self.params, self.fsw, 1, 1, self.forwarding)

    def bundle(self) -> list[mavlink.MAVLink_message]:
        """The PARAM_SET frames of the next telemetry bundle, as the supervisor parses them."""
        return [
            wire(GCS.param_set_encode(0, 0, e.param_id.encode(), encode_value(e, v), e.param_type))
            for e, v in self.forwarding.to_send()
        ]

    def answer(self, param_id: str, value: object) -> None:
        """The supervisor's PARAM_VALUE with ``value`` in force."""
        e = BY_ID[param_id]
        m = wire(
            GCS.param_value_encode(e.param_id.encode(), encode_value(e, value), e.param_type, 0, 0)
        )
        self.forwarding.on_value(m.param_id, m.param_value)

    def settle(self) -> list[mavlink.MAVLink_message]:
        """What the tools get once the supervisor has answered (gcs_link's _settle_params)."""
        out = []
        writer = self.server.writer
        for s in self.forwarding.take_settled():
            out += [
                wire(r)
                for r in self.server.settle(s.entry, s.value, lambda p, s=s: writer.settle(s, p))
            ]
        return out


def texts(msgs) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


def test_a_supervisor_field_is_in_force_only_once_the_supervisor_took_it():
    link = Link()
    assert ask(link.server, param_set("SUP_TAKEOFF_ALT", 40.0)) == []  # no answer yet
    assert link.server.params.supervisor.takeoff_altitude == 30.0
    (frame,) = link.bundle()  # it goes with every bundle until answered
    assert frame.param_id == "SUP_TAKEOFF_ALT" and frame.param_value == 40.0
    assert len(link.bundle()) == 1
    link.answer("SUP_TAKEOFF_ALT", 40.0)
    (value,) = link.settle()
    assert value.get_type() == "PARAM_VALUE" and value.param_value == pytest.approx(40.0)
    assert link.server.params.supervisor.takeoff_altitude == 40.0
    assert link.bundle() == []
    link.answer("SUP_TAKEOFF_ALT", 40.0)  # a copy of the answer changes nothing
    assert link.settle() == []


def test_a_value_the_supervisor_refused_is_never_shown_as_in_force():
    link = Link()
    ask(link.server, param_set("WC_MAX_FORCE", 1000.0))
    link.answer("WC_MAX_FORCE", 1100.0)  # it keeps its value (its STATUSTEXT says why)
    value, text = link.settle()
    assert value.param_value == pytest.approx(1100.0)
    assert "WC_MAX_FORCE" in text.text and "supervisor keeps 1100" in text.text
    assert link.server.params.winch_control.max_force == 1100.0


def test_without_a_supervisor_or_when_it_is_lost_the_old_value_stays():
    link = Link(connected=False)
    value, text = ask(link.server, param_set("SUP_CYCLES", int_bits(5), INT32))
    assert decode_value(BY_ID["SUP_CYCLES"], value.param_value) == 2
    assert NOT_CONNECTED in text.text and link.bundle() == []
    link.connected = True
    assert ask(link.server, param_set("SUP_CYCLES", int_bits(5), INT32)) == []
    link.forwarding.abandon()  # the failsafe forgot the supervisor
    value, text = link.settle()
    assert decode_value(BY_ID["SUP_CYCLES"], value.param_value) == 2 and LOST in text.text
    assert link.server.params.supervisor.cycles == 2 and link.bundle() == []


def test_one_set_per_group_waits_and_out_of_range_never_leaves_the_vehicle():
    link = Link()
    assert ask(link.server, param_set("CTL_FLIGHT_SPEED", 20.0)) == []
    # another field of the group, the flight software's own too, waits for the answer
    for param_id in ("CTL_MAX_TILT", "CTL_FLIGHT_SPEED"):
        value = 0.5 if param_id == "CTL_MAX_TILT" else 21.0
        _, text = ask(link.server, param_set(param_id, value))
        assert text.text.endswith("busy, CTL_FLIGHT_SPEED pending")
    # the same set again (a tool's retry) waits as before; another group goes on its own
    assert ask(link.server, param_set("CTL_FLIGHT_SPEED", 20.0)) == []
    assert ask(link.server, param_set("LF_EXTRA_LENGTH", 2.0)) == []
    assert [m.param_id for m in link.bundle()] == ["CTL_FLIGHT_SPEED", "LF_EXTRA_LENGTH"]
    # refused by the tree: answered at once, nothing forwarded
    value, text = ask(link.server, param_set("SUP_TAKEOFF_ALT", -1.0))
    assert value.param_value == pytest.approx(30.0) and "must be > 0" in text.text
    assert len(link.bundle()) == 2


def test_a_shared_field_reaches_the_flight_software_after_the_supervisor():
    link = Link()
    ask(link.server, param_set("TT_TGT_AZ", 0.6))
    assert link.fsw.params.tethered.target_azimuth == 0.52
    link.answer("TT_TGT_AZ", 0.6)
    link.settle()
    assert link.fsw.params.tethered.target_azimuth == 0.6  # disarmed: at once
    link.fsw.armed = True
    ask(link.server, param_set("CTL_FLIGHT_SPEED", 20.0))
    link.answer("CTL_FLIGHT_SPEED", 20.0)
    _, text = link.settle()
    assert "applies at next mode change" in text.text
    assert link.fsw.pending_params.control.flight_speed == 20.0


def test_the_rates_stay_read_only():
    link = Link()
    for param_id in ("CTL_RATE_HZ", "SUP_RATE_HZ", "WC_RATE_HZ", "LF_RATE_HZ"):
        _, text = ask(link.server, param_set(param_id, 200.0))
        assert "read-only: sets the schedule" in text.text
    assert link.bundle() == []


def test_the_supervisor_takes_refuses_and_forwards_the_winch_groups():
    owner = GroundParams(Params())
    job = OperatorMission(Params(), progress=False)
    e = BY_ID["WC_MAX_FORCE"]
    a = owner.handle("WC_MAX_FORCE", 1000.0, REAL32, job, winch_alive=False)
    assert a.refused == "winch controller lost" and a.value == 1100.0 and owner.revision == 0
    a = owner.set(e, 100.0, job, winch_alive=True)  # below min_force: its copy's cross-check
    assert "must be < winch_control.max_force" in a.refused and owner.revision == 0
    a = owner.set(e, 1000.0, job, winch_alive=True)
    assert (a.refused, a.note, a.winch, a.value) == (None, AT_NEXT_WINCH_MODE, True, 1000.0)
    assert owner.revision == 1 and job.params.winch_control.max_force == 1000.0
    repeat = owner.set(e, 1000.0, job, winch_alive=True)  # a lost answer: no new revision
    assert not repeat.changed and repeat.refused is None and owner.revision == 1
    a = owner.set(BY_ID["SUP_TAKEOFF_ALT"], 40.0, HoldMission(), winch_alive=True)
    assert a.refused == "job hold takes none" and a.value == 30.0
    a = owner.handle("SUP_CYCLES", 3.0, REAL32, job, winch_alive=True)  # INT32 sent as REAL32
    assert a.refused == "wrong type"
    assert owner.handle("NO_SUCH", 1.0, REAL32, job, winch_alive=True) is None


def test_a_running_generation_takes_new_values_at_the_next_phase_change():
    params = Params()
    sup, _, t = drive_to(Phase.TAKEOFF, 0, params)
    new = dataclasses.replace(
        params, supervisor=dataclasses.replace(params.supervisor, start_distance=250.0)
    )
    new = dataclasses.replace(new, low_force=dataclasses.replace(new.low_force, extra_length=2.0))
    assert sup.take_params(new)  # the start distance waits; the low force is taken at once
    assert (
        sup.params.low_force.extra_length == 2.0 and sup.params.supervisor.start_distance == 280.0
    )
    # the take-off goes on with its set-points
    held = sup.update(make_inputs(t, **{**exit_fields(Phase.TAKEOFF, params), "hovering": False}))
    assert held.phase is Phase.TAKEOFF and held.target == target_position(Phase.TAKEOFF, params)
    entered = sup.update(make_inputs(t + 1, **exit_fields(Phase.TAKEOFF, params)))
    assert entered.phase is Phase.HOVER_TO_START and entered.first_entry
    assert entered.target == target_position(Phase.HOVER_TO_START, new)
    assert sup.params == new


def test_a_generation_waits_for_its_next_phase_and_keeps_the_requested_strategy():
    job = OperatorMission(Params(), progress=False)
    job._start(_inputs_on_pad(), 1, "rotation")
    assert isinstance(job.active, PumpingMission)
    p = job.params
    fast = dataclasses.replace(p, control=dataclasses.replace(p.control, flight_speed=20.0))
    assert job.take_params(fast, "control.flight_speed") == AT_NEXT_PHASE
    assert job.active.params.control.flight_speed == 28.0  # not in this phase yet
    assert job.active.supervisor._next_params.control.flight_speed == 20.0
    free = dataclasses.replace(
        fast, supervisor=dataclasses.replace(p.supervisor, strategy="free-flight")
    )
    assert job.take_params(free, "supervisor.strategy") == "applies at next generation"
    assert job.active.supervisor._next_params.supervisor.strategy == "rotation"
    assert job.active.supervisor._next_params.supervisor.cycles == 1
    assert job.active.supervisor._next_params.control.flight_speed == 20.0
    # the next generation starts with the tree: the idle job takes it at once
    job.active = None
    assert job.take_params(free, "supervisor.strategy") is None and job.params == free


def _inputs_on_pad() -> SimpleNamespace:
    """What a start reads of the mission's inputs: the time, and the drone on the pad."""
    return SimpleNamespace(t=0.0, drone=SimpleNamespace(landed=True))


def test_the_winch_takes_low_force_at_once_and_its_laws_at_the_next_mode_change():
    params = Params()
    node = WinchNode(params)
    lf = dataclasses.replace(params.low_force, extra_length=2.0)
    wc = dataclasses.replace(params.winch_control, max_force=1000.0)
    rec = WinchParams.of(dataclasses.replace(params, low_force=lf, winch_control=wc), 40_000, 1)
    new = WinchParams.unpack(rec.pack()).tree(node.params)
    assert node.param_values() != rec.values  # new to the node: the process takes it
    node.take_params(new)
    assert node.param_values() == rec.values  # its repeats are not
    assert node.station.low_force.config.extra_length == 2.0
    assert node.station.generation.config.max_force == 1100.0  # the running laws keep theirs
    sp = WinchSetpoint(80_000, int(WinchMode.LOW_FORCE), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    assert node.set_setpoint(sp) is False  # the same mode: no change
    sp = dataclasses.replace(sp, mode=int(WinchMode.GENERATION))
    assert node.set_setpoint(sp) is True
    assert node.station.generation.config.max_force == 1000.0 and node.pending is None
    # a record whose values break the tree's cross-check is refused (the process counts it)
    values = list(rec.values)
    values[WINCH_PARAM_FIELDS.index("winch_control.min_force")] = 1050.0  # above max_force 1000 N
    with pytest.raises(ConfigError, match="min_force"):
        WinchParams(0, 2, tuple(values)).tree(node.params)


def test_the_commands_of_the_next_phase_carry_the_new_airspeed_and_figure_of_eight():
    params = Params()
    mission = PumpingMission(params, progress=False)
    sup, _, t = drive_to(Phase.TRACTION, 1, params)
    mission.supervisor = sup  # a generation in traction (synthetic inputs)
    c, tt = params.control, params.tethered
    new = dataclasses.replace(
        params,
        control=dataclasses.replace(c, flight_speed=20.0),
        tethered=dataclasses.replace(tt, target_azimuth=0.6),
    )
    assert mission.take_params(new, "control.flight_speed") == AT_NEXT_PHASE
    drone = SimpleNamespace(mode=FlightMode.TETHERED, position=(90.0, 40.0, 60.0), landed=False)
    inputs = SimpleNamespace(drone=drone)
    # traction -> free-flight reentry: FLY_FREE at the new airspeed
    out = sup.update(make_inputs(t, **exit_fields(Phase.TRACTION, params)))
    mission.params = sup.params  # as PumpingMission.update does after the supervisor's step
    assert out.phase is Phase.REENTRY and out.first_entry
    (glide,) = mission._commands(out, inputs)
    assert glide.action is Action.FLY_FREE and glide.args[3] == 20.0
    # the next traction: the figure of eight with the new side targets
    for phase in (Phase.REENTRY, Phase.TRANSITION_TO_TRACTION):
        out = sup.update(make_inputs(t + 1, **exit_fields(phase, new)))
        t += 1
    mission.params = sup.params
    assert out.phase is Phase.TRACTION
    (pattern,) = mission._commands(out, inputs)
    assert pattern.action is Action.FLY_TETHERED_PATTERN
    assert pattern.args[2] == pytest.approx(0.6) and params.tethered.target_azimuth == 0.52


def test_a_supervisor_that_comes_back_gets_the_values_set_before_and_wins_where_it_keeps_its_own():
    link = Link()
    for param_id, value in (("SUP_TAKEOFF_ALT", 40.0), ("SUP_START_DST", 250.0)):
        ask(link.server, param_set(param_id, value))
        link.answer(param_id, value)
        link.settle()
    ask(link.server, param_set("WC_MAX_FORCE", 1000.0))
    link.answer("WC_MAX_FORCE", 1000.0)
    link.settle()
    link.forwarding.abandon()  # lost; a restarted supervisor starts from the launch tree
    assert link.bundle() == []
    link.forwarding.resync(differing(link.params, link.server.params))
    # one per group at a time: the second supervisor field waits for the first's answer
    assert [m.param_id for m in link.bundle()] == ["WC_MAX_FORCE", "SUP_TAKEOFF_ALT"]
    link.answer("SUP_TAKEOFF_ALT", 40.0)  # taken: nothing to tell the tools
    link.answer("WC_MAX_FORCE", 1100.0)  # kept its own (e.g. its winch controller is gone)
    assert [m.param_id for m in link.bundle()] == ["SUP_START_DST"]
    value, text = link.settle()
    assert value.param_id == "WC_MAX_FORCE" and value.param_value == pytest.approx(1100.0)
    assert "supervisor kept 1100" in text.text
    assert link.server.params.winch_control.max_force == 1100.0  # what flies is what is shown
    link.answer("SUP_START_DST", 250.0)
    assert link.settle() == [] and link.bundle() == []
    assert link.server.params.supervisor.start_distance == 250.0
