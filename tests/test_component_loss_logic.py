"""The pure pieces of the component-loss failsafes (docs/reliability.md), without
processes: the flight software's link failsafe, the tension hold of the drive and of the winch
controller, the drive's watchdog, the supervisor's winch-lost abort."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from awe_core.tension_hold import HOLD_TIME_CONSTANT, TensionHold, hold_torque
from firmware_py.link_failsafe import Action, LinkFailsafe, LinkMonitor, Step, VehicleView
from firmware_py.modes import FlightMode
from groundstation.supervisor import WINCH_LOST, Phase, WinchMode
from groundstation.winch_station import WinchMeasurement, WinchStation
from links.winch import DriveState
from sim.drive_failsafe import DriveFailsafe
from tests.conftest import make_params
from tests.test_supervisor import drive_to, exit_fields, make_inputs
from tests.test_supervisor import make_params as supervisor_params
from tools.stack.firmware_process import Failsafes

M = FlightMode
TETHERED = VehicleView(M.TETHERED, armed=True, landed=False)
HOVER = VehicleView(M.HOVER, armed=True, landed=False)
LANDING = VehicleView(M.LAND, armed=True, landed=False)
ON_PAD = VehicleView(M.IDLE, armed=False, landed=True)


# --- link monitor and the supervisor-lost sequence -----------------------------------------------


def test_monitor_is_lost_only_after_being_heard_and_silent_longer_than_its_timeout():
    m = LinkMonitor(1.0)
    assert not m.lost(100.0)  # never heard: a tool that never came is not lost
    m.heard(10.0)
    assert not m.lost(11.0) and m.lost(11.01)
    m.heard(11.5)
    assert not m.lost(12.0)
    m.declare_lost()  # a lockstep wait gave up
    assert m.lost(11.5)
    m.heard(12.0)
    assert not m.lost(12.0)


def test_monitor_with_a_wall_clock_needs_the_silence_on_both_clocks():
    """up --speed 4: 1 s simulated is 0.25 s of wall clock; a stall that short is no loss."""
    m = LinkMonitor(1.0)
    m.heard(10.0, wall=500.0)
    assert not m.lost(11.2, wall=500.3)  # 1.2 s simulated, 0.3 s wall: a stall
    assert m.lost(14.1, wall=501.03)  # silent 1.03 s of wall clock too
    m.heard(15.0)  # heard without a wall clock: the simulated one alone counts
    assert m.lost(16.01, wall=501.1)


def fly_failsafe(views: list[tuple[float, VehicleView]], heard_until: float, delay: float = 10.0):
    """Feed ``views`` (t, vehicle) to a failsafe whose supervisor is heard every 40 ms up to
    ``heard_until``; the (t, output) of every update that said or did something."""
    params = make_params(f"failsafe.supervisor_land_delay={delay}")
    fs = LinkFailsafe(params.failsafe)
    said = []
    for t, view in views:
        if t <= heard_until:
            fs.supervisor.heard(t)
        out = fs.update(t, 0.0, view)
        if out.actions or out.messages:
            said.append((t, out))
    return fs, said


class SupervisorLink:
    """The firmware process's supervisor link as Failsafes reads it: a count of the messages
    handled, and whether it was told to forget its peer."""

    def __init__(self) -> None:
        self.heard, self.ending, self.generation, self.forgotten = 0, False, None, 0

    def forget_supervisor(self) -> None:
        self.forgotten += 1


def test_what_a_failed_lockstep_wait_handled_does_not_undo_the_loss_it_declares():
    """As a CI run's firmware log reads (one more answered wait than usual, 25 bundles sent again
    against 10): the firmware sent a bundle again to a slow supervisor, which answered the copy
    too and died at the next bundle; that repeated answer, handled while the firmware waited in
    vain, counted as hearing the supervisor after the wait gave up, and the failsafe began one
    mission instant late (5.044 s instead of 5.004 s)."""
    ground = SupervisorLink()
    ctx = SimpleNamespace(params=make_params(), log=lambda message: None)
    node = SimpleNamespace(fsw=None, state=None)  # no flight software: only the monitors run
    failsafes = Failsafes(ctx, node, ground, SimpleNamespace(received=0))
    ground.heard = 3
    failsafes.step(4.964)  # the answer to the bundle of 4.96 s
    ground.heard = 4  # during the wait for 5.00 s: the answer to the copy of 4.96 s
    failsafes.supervisor_lost()
    failsafes.step(5.004)
    assert failsafes.logic.supervisor.lost(5.004) and ground.forgotten == 1
    ground.heard = 5  # a message after the loss: a supervisor that is back
    failsafes.step(5.008)
    assert not failsafes.logic.supervisor.lost(5.008)


def test_supervisor_lost_in_taut_tether_flight_holds_then_transitions_lands_and_disarms():
    params = make_params()
    timeout = params.failsafe.supervisor_timeout
    dt = 0.04
    views = [(round(i * dt, 2), TETHERED) for i in range(0, 500)]  # 0 .. 20 s in TT flight
    views += [(20.04, HOVER)]  # the transition ended in hover
    views += [(20.04 + i * dt, LANDING) for i in range(1, 40)]  # landing at once
    views += [(22.0, ON_PAD)]
    fs, said = fly_failsafe(views, heard_until=5.0, delay=10.0)
    (t1, hold), (t2, trans), (t3, land), (t4, done) = said
    assert t1 == pytest.approx(5.0 + timeout, abs=dt + 1e-9)
    assert hold.actions == [] and hold.messages == ["Supervisor lost: hold TETHERED 10 s"]
    assert t2 == pytest.approx(t1 + 10.0, abs=dt + 1e-9)  # the hold lasts the land delay
    assert trans.actions == [Action.TRANSITION_TO_HOVER]
    assert trans.messages == ["Supervisor lost: transition to hover"]
    assert t3 == pytest.approx(20.04) and land.actions == [Action.LAND]
    assert land.messages == ["Supervisor lost: landing on the spot"]
    assert (
        t4 == 22.0 and done.actions == [] and done.messages == ["Supervisor lost: landed, disarmed"]
    )
    assert fs.supervisor_done(22.0)  # silent since 5 s, longer than timeout + delay


def test_supervisor_lost_while_hovering_lands_at_once_after_the_delay():
    views = [(i * 0.04, HOVER) for i in range(0, 102)]  # hovering to 4.04 s
    views += [(4.08 + i * 0.04, LANDING) for i in range(0, 50)]  # then landing
    fs, said = fly_failsafe(views, heard_until=1.0, delay=2.0)
    assert [out.actions for _, out in said] == [[], [Action.LAND]]
    assert said[1][0] == pytest.approx(1.0 + 1.0 + 2.0, abs=0.05)  # timeout + delay
    assert fs.landing and not fs.supervisor_done(8.0)


def test_supervisor_back_during_the_hold_clears_the_failsafe():
    views = [(i * 0.04, TETHERED) for i in range(0, 200)]
    params = make_params("failsafe.supervisor_land_delay=5")
    fs = LinkFailsafe(params.failsafe)
    messages = []
    for t, view in views:
        if t <= 1.0 or t >= 4.0:  # silent from 1 s to 4 s: lost at 2 s, back at 4 s
            fs.supervisor.heard(t)
        out = fs.update(t, 0.0, view)
        assert out.actions == []
        messages += out.messages
    assert messages == ["Supervisor lost: hold TETHERED 5 s", "Supervisor back: failsafe cleared"]
    assert fs.supervisor_step is Step.NORMAL


def test_supervisor_lost_with_the_drone_disarmed_on_the_pad_is_done_at_once():
    fs, said = fly_failsafe([(0.0, ON_PAD), (2.0, ON_PAD)], heard_until=0.0, delay=10.0)
    assert [out.messages for _, out in said] == [["Supervisor lost: landed, disarmed"]]
    # the vehicle's part ends only after timeout + delay of silence: a stall does not end it
    assert not fs.supervisor_done(10.9) and fs.supervisor_done(11.0)


def test_landing_resumed_when_something_else_takes_over():
    fs, said = fly_failsafe([(0.0, HOVER), (1.5, HOVER), (1.6, HOVER)], heard_until=0.0, delay=0)
    assert said[-1][1].actions == [Action.LAND]  # started the landing
    out = fs.update(1.7, 0.0, HOVER)  # a hover again (a ground tool's Hold): land again
    assert out.actions == [Action.LAND]


# --- ground link -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("action", "view", "expected"),
    [
        ("continue", TETHERED, []),
        ("land", TETHERED, [Action.TRANSITION_TO_HOVER]),
        ("land", HOVER, [Action.LAND]),
        (
            "land",
            VehicleView(M.TETHERED, armed=True, landed=False, generating=True),
            [Action.STOP_GENERATION],
        ),
    ],
)
def test_ground_link_loss_continues_or_lands(action, view, expected):
    params = make_params(f'failsafe.ground_link_action="{action}"')
    fs = LinkFailsafe(params.failsafe)
    timeout = params.failsafe.ground_link_timeout
    fs.ground.heard(100.0)
    fs.supervisor.heard(0.0)
    assert fs.update(0.0, 100.0 + timeout, view).messages == []  # not yet
    out = fs.update(0.0, 100.0 + timeout + 0.01, view)
    assert out.actions == expected
    assert out.messages[0] == f"Ground link lost: {action}"
    after = LANDING if expected == [Action.LAND] else view  # the flight software obeyed
    assert fs.update(0.0, 200.0, after).messages == []  # said once
    fs.ground.heard(201.0)
    assert fs.update(0.0, 201.0, after).messages == ["Ground link back"]


def test_ground_link_never_heard_is_never_lost():
    fs = LinkFailsafe(make_params('failsafe.ground_link_action="land"').failsafe)
    fs.supervisor.heard(0.0)
    assert fs.update(0.0, 1e6, HOVER).messages == []


# --- the tension hold ------------------------------------------------------------------------


def test_hold_torque_brakes_yields_above_the_hold_force_and_never_reels_a_slack_tether_in():
    w = make_params().winch
    r, j, beta = w.radius, w.inertia, w.friction
    hold = 300.0

    def torque(force: float, speed: float) -> float:
        return hold_torque(force, speed, hold, r, j, beta)

    # at rest under a force below the hold: exactly the torque that keeps the drum still
    assert torque(200.0, 0.0) == pytest.approx(200.0 * r)
    # reeling out below the hold: decelerates with the time constant
    w0 = 10.0
    accel = (200.0 * r - torque(200.0, w0) - beta * w0) / j
    assert accel == pytest.approx(-w0 / HOLD_TIME_CONSTANT)
    # above the hold force the torque stays at r x hold: the drum yields (accelerates outwards)
    assert torque(800.0, 0.0) == pytest.approx(hold * r)
    assert (800.0 * r - torque(800.0, 0.0)) / j > 0.0
    # a slack tether at rest: no torque at all (nothing pulls the drone in)
    assert torque(0.0, 0.0) == 0.0
    # reeling in on a slack tether: the torque brakes the reel-in (never drives it)
    assert torque(0.0, -5.0) < 0.0 and (0.0 * r - torque(0.0, -5.0)) / j > 0.0
    # the limit holds for any state, inside the machine's torque limit
    for force in (0.0, 100.0, 1500.0):
        for speed in (-50.0, 0.0, 50.0):
            assert abs(torque(force, speed)) <= hold * r + 1e-12 < w.max_torque


def test_tension_hold_force_is_the_taut_one_until_the_tether_was_slack_long_enough():
    params = make_params()
    f, w = params.failsafe, params.winch
    dt = 0.008
    taut = TensionHold(f, w, tether_force=400.0)
    assert taut.hold_force == f.winch_hold_force == 300.0
    assert taut.update(800.0, 0.0, dt) == pytest.approx(300.0 * w.radius)
    steps = round(f.tether_break_time / dt)
    for _ in range(steps - 1):  # slack, but not yet long enough
        taut.update(0.0, 0.0, dt)
    assert taut.hold_force == 300.0
    taut.update(50.0, 0.0, dt)  # taut again: the slack time starts over
    for _ in range(steps):
        taut.update(0.0, 0.0, dt)
    assert taut.hold_force == f.winch_slack_hold_force == 20.0
    assert taut.update(800.0, 0.0, dt) == pytest.approx(20.0 * w.radius)  # for good
    slack = TensionHold(f, w, tether_force=5.0)  # slack when the hold began (a hover)
    assert slack.hold_force == 20.0


def test_winch_station_hold_mode_uses_the_tension_hold():
    params = make_params("failsafe.winch_hold_force=250")
    station = WinchStation(params)
    station.set_mode(WinchMode.HOLD)
    w = params.winch
    m = WinchMeasurement(200.0, 2.0, 600.0, (150.0, 0.0, 50.0), (0.0, 20.0, 0.0))
    expected = hold_torque(600.0, 2.0 / w.radius, 250.0, w.radius, w.inertia, w.friction)
    assert station.update(m) == expected == pytest.approx(250.0 * w.radius)


def test_drive_failsafe_takes_over_when_the_controller_is_gone_and_hands_back():
    params = make_params("failsafe.winch_timeout=0.5")
    fs = DriveFailsafe(params)
    assert fs.check(1.0, controller_gone=False) is None and not fs.lost  # never commanded
    fs.commanded(1.0)
    assert fs.check(1.5, controller_gone=False) is None  # silent 0.5 s: not yet
    message = fs.check(1.51, controller_gone=False)  # real time: silent longer than the timeout
    assert fs.lost and "silent 0.51 s" in message
    assert fs.check(2.0, controller_gone=True) is None  # said once
    cmd = fs.torque(DriveState(2_000_000, 10.0, 5.0, 400.0))  # taut: the taut hold force
    w = params.winch
    assert cmd.time_usec == 2_000_000
    assert cmd.torque == hold_torque(400.0, 5.0, 300.0, w.radius, w.inertia, w.friction)
    assert fs.commanded(2.1).startswith("winch controller back") and not fs.lost
    gone = DriveFailsafe(params)
    assert "token is gone" in gone.check(0.0, controller_gone=True)  # lockstep: the token
    slack = gone.torque(DriveState(0, 0.0, 5.0, 0.0))  # slack as the hold begins: 20 N at most
    assert slack.torque == hold_torque(0.0, 5.0, 20.0, w.radius, w.inertia, w.friction)


# --- the supervisor's abort ------------------------------------------------------------------


def test_winch_lost_in_traction_aborts_with_its_reason_and_lands():
    params = supervisor_params()
    sup, _, t = drive_to(Phase.TRACTION, 1, params)
    fields = exit_fields(Phase.TRACTION, params) | {"position": (90.0, 0.0, 40.0)}
    fields.pop("tether_length")  # traction not over: only the winch loss moves the mission
    out = sup.update(make_inputs(t, **fields, winch_lost=True))
    assert out.phase is Phase.TRANSITION_TO_HOVER
    assert sup.abort_reason == WINCH_LOST == "winch controller lost"
    assert any("abort: winch controller lost" in e for e in out.events)
    assert math.isfinite(out.phase_time)


def after_an_abort(phase: Phase, cycle: int, height: float) -> dict[str, tuple[Phase, str | None]]:
    """Phase and abort reason after one update in ``phase`` (``cycle``), ``height`` [m] above the
    glide's end, with the winch controller lost and, for comparison, with a land request."""
    params = supervisor_params()
    s = params.supervisor
    high = (90.0, 0.0, s.landing_glide_altitude + s.glide_end_margin + height)
    outcome = {}
    for cause in ("winch_lost", "land_requested"):
        sup, _, t = drive_to(phase, cycle, params)
        fields = exit_fields(phase, params) | {"position": high}
        fields.pop("tether_length")  # the phase not over: only the cause moves the mission
        out = sup.update(make_inputs(t, **fields, **{cause: True}))
        outcome[cause] = (out.phase, sup.abort_reason)
    return outcome


@pytest.mark.parametrize("phase", [Phase.TRACTION, Phase.REENTRY])
def test_winch_lost_high_up_skips_the_landing_glide(phase):
    # the glide flies over the station and on, further than the braked drum's tether reaches;
    # a land request from the same state glides (the paper's landing manoeuvre)
    assert after_an_abort(phase, 1, 20.0) == {
        "winch_lost": (Phase.TRANSITION_TO_HOVER, WINCH_LOST),
        "land_requested": (Phase.LANDING_GLIDE, "land requested"),
    }


def test_winch_lost_in_the_landing_glide_cuts_it_short():
    # already on the way down, but the glide needs the winch: killed in the default mission's
    # glide it went on and snatched the slack tether taut at 986 N (docs/reliability.md)
    assert after_an_abort(Phase.LANDING_GLIDE, 2, 40.0) == {
        "winch_lost": (Phase.TRANSITION_TO_HOVER, WINCH_LOST),
        "land_requested": (Phase.LANDING_GLIDE, None),
    }
