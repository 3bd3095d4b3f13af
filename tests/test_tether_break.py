"""Tether-break failsafe on synthetic states (groundstation/tether_break.py, the supervisor's
"tether break" cause and the winch's brake mode; docs/supervisor.md, "Tether break")."""

from __future__ import annotations

import dataclasses
import math

import pytest

from awe_core.params import load_params
from groundstation.supervisor import (
    Phase,
    Supervisor,
    SupervisorInputs,
    WinchMode,
    start_point,
)
from groundstation.tether_break import OVERSTRETCH_MARGIN, OVERSTRETCH_TIME, TetherBreakDetector
from groundstation.winch_station import WinchMeasurement, WinchStation

PARAMS = load_params()
BREAK_FORCE = PARAMS.failsafe.tether_break_force
BREAK_TIME = PARAMS.failsafe.tether_break_time
DT = 1.0 / PARAMS.supervisor.rate_hz
TAUT_MIN_FORCE = PARAMS.supervisor.taut_min_force
PULL_TIME = PARAMS.failsafe.tether_pull_time


def detector() -> TetherBreakDetector:
    return TetherBreakDetector(PARAMS, TAUT_MIN_FORCE)


def feed(d: TetherBreakDetector, t0: float, duration: float, force: float, **kw) -> float:
    """Updates every DT from t0 for ``duration`` [s] at ``force``; the next time."""
    kw = {"phase": "TRACTION", "watched": True, "starts_slack": False} | kw
    n = round(duration / DT)
    for k in range(n):
        d.update(t0 + k * DT, kw["phase"], kw["watched"], kw["starts_slack"], force)
    return t0 + n * DT


def test_a_force_below_the_break_force_for_the_break_time_is_a_break():
    d = detector()
    t = feed(d, 0.0, 5.0, 300.0)
    t = feed(d, t, BREAK_TIME, 0.0)  # the last update is BREAK_TIME - DT after the first
    assert not d.broken
    assert d.update(t, "TRACTION", True, False, 0.0) and d.broken
    assert d.update(t + 1.0, "LANDING", False, False, 500.0)  # latched


def test_a_shorter_slack_or_a_force_at_the_threshold_is_no_break():
    d = detector()
    t = 0.0
    for _ in range(5):  # slack moments just shorter than the break time, the timer restarts
        t = feed(d, t, BREAK_TIME - DT, 0.0)
        t = feed(d, t, DT, 200.0)
    t = feed(d, t, 3 * BREAK_TIME, BREAK_FORCE)  # not below it
    assert not d.broken


def test_unwatched_phases_and_a_slack_start_are_no_break():
    d = detector()
    t = feed(d, 0.0, 3 * BREAK_TIME, 0.0, phase="REENTRY", watched=False)
    # a transition starts slack: no break until it has pulled for the pull time
    t = feed(d, t, 3 * BREAK_TIME, 0.0, phase="TRANSITION", starts_slack=True)
    assert not d.broken
    t = feed(d, t, PULL_TIME + DT, TAUT_MIN_FORCE, phase="TRANSITION", starts_slack=True)
    feed(d, t, BREAK_TIME + DT, 0.0, phase="TRANSITION", starts_slack=True)
    assert d.broken


def test_a_snatch_of_a_slack_tether_is_no_pull():
    """Pulls just shorter than the pull time, each followed by a long slack: no break; the
    first pull that lasts the pull time arms the watch."""
    d = detector()
    kw = {"phase": "TRACTION", "starts_slack": True}
    t = 0.0
    for _ in range(3):
        t = feed(d, t, PULL_TIME, 300.0, **kw)  # the last update is PULL_TIME - DT after the first
        t = feed(d, t, 2 * BREAK_TIME, 0.0, **kw)
    assert not d.broken and d.low_since is None
    t = feed(d, t, PULL_TIME + DT, 300.0, **kw)
    feed(d, t, BREAK_TIME + DT, 0.0, **kw)
    assert d.broken and d.cue == "slack"


def test_a_phase_change_restarts_the_timer():
    d = detector()
    t = feed(d, 0.0, BREAK_TIME - DT, 0.0, phase="A")
    feed(d, t, BREAK_TIME - DT, 0.0, phase="B")
    assert not d.broken


def reach(length: float) -> float:
    """An intact tether's reach for the drone's CG, written out: L (1 + eps_max) + |r_att|."""
    lever = math.dist(PARAMS.drone.tether_attachment, (0.0, 0.0, 0.0))
    return length * (1 + PARAMS.tether.max_elongation) + lever


def overstretch(d: TetherBreakDetector, t0: float, duration: float, distance: float) -> float:
    """Updates every DT in an unwatched phase, slack, 300 m of tether, the drone at ``distance``."""
    n = round(duration / DT)
    for k in range(n):
        d.update(t0 + k * DT, "REENTRY", False, False, 0.0, 300.0, distance)
    return t0 + n * DT


def test_a_drone_beyond_the_reach_of_an_intact_tether_is_a_break_in_any_phase():
    d = detector()
    edge = reach(300.0) + OVERSTRETCH_MARGIN
    t = overstretch(d, 0.0, 30.0, edge - 0.01)  # at the reach plus margin: intact
    t = overstretch(d, t, DT, edge + 50.0)  # one wild sample is no break
    t = overstretch(d, t, 10 * DT, edge - 0.01)
    assert not d.broken
    first = t
    while not d.update(t, "REENTRY", False, False, 0.0, 300.0, edge + 0.01):
        t += DT
        assert t - first < 1.0
    # at the first update OVERSTRETCH_TIME after the first sample beyond the reach
    assert OVERSTRETCH_TIME - 1e-9 <= t - first < OVERSTRETCH_TIME + DT
    assert d.cue == "overstretch"


TRACTION = {
    "position": (250.0, 40.0, 130.0),
    "velocity": (3.0, 25.0, 5.0),
    "airspeed": 30.0,
    "armed": True,
    "landed": False,
    "hovering": False,
    "in_tethered_flight": True,
    "tether_length": 300.0,
    "tether_force": 300.0,
    "reel_speed": 2.0,
    "wind_speed": 7.0,
}


def in_traction(strategy: str = "free-flight") -> tuple[Supervisor, float]:
    """A supervisor flown into TRACTION by its gates (synthetic states, 1 s apart)."""
    params = load_params(overrides=[f"supervisor.strategy={strategy}"])
    sup = Supervisor(params, Phase.TAKEOFF)
    hover = TRACTION | {"hovering": True, "in_tethered_flight": False, "tether_force": 0.0}
    start = start_point(params)
    at_start = math.dist(start, (0.0, 0.0, 0.0)) + params.low_force.extra_length
    steps = [
        hover | {"position": (0.0, 0.0, 30.0), "velocity": (0, 0, 0), "tether_length": 33.0},
        hover | {"position": start, "velocity": (0, 0, 0), "tether_length": at_start},
        TRACTION | {"hovering": True, "tether_length": 110.0},
    ]
    t = 0.0
    for fields in steps:
        sup.update(SupervisorInputs(t=t, **fields))
        t += 1.0
    assert sup.phase is Phase.TRACTION, sup.phase
    return sup, t


def pulling(sup: Supervisor, t: float, fields: dict | None = None) -> float:
    """Feed a pulling traction for the pull time, after which the slack cue watches; returns the
    next time [s]."""
    for _ in range(round(PULL_TIME / DT) + 1):
        out = sup.update(SupervisorInputs(t=t, **(TRACTION if fields is None else fields)))
        t += DT
    assert out.phase is Phase.TRACTION and out.winch_mode is WinchMode.GENERATION
    return t


@pytest.mark.parametrize("strategy", ["free-flight", "rotation"])
def test_the_supervisor_aborts_with_tether_break_and_brakes_the_winch(strategy):
    sup, t = in_traction(strategy)
    t0 = pulling(sup, t)
    broken = TRACTION | {"tether_force": 0.0}
    steps = round((BREAK_TIME + 1) / DT)
    outs = [sup.update(SupervisorInputs(t=t0 + k * DT, **broken)) for k in range(steps)]
    first = next(i for i, o in enumerate(outs) if o.phase is not Phase.TRACTION)
    assert first * DT == pytest.approx(BREAK_TIME)
    hit = outs[first]
    assert hit.phase is Phase.LANDING_GLIDE  # 130 m high: the landing glide first
    assert any("abort: tether break" in e for e in hit.events), hit.events
    assert any(f"tether break: 0 N for {BREAK_TIME:g} s in TRACTION" in e for e in hit.events), (
        hit.events
    )
    assert sup.abort_reason == "tether break" and sup.tether_broken
    assert all(o.winch_mode is WinchMode.BRAKE for o in outs[first:])
    assert all(o.winch_mode is WinchMode.GENERATION for o in outs[:first])
    # the landing goes on through its gates, the winch still braked
    low = broken | {"position": (20.0, 0.0, 50.0), "velocity": (-20.0, 0.0, -2.0)}
    out = sup.update(SupervisorInputs(t=t0 + BREAK_TIME + 2.0, **low))
    assert out.phase is Phase.TRANSITION_TO_HOVER and out.winch_mode is WinchMode.BRAKE


def test_a_break_near_the_ground_goes_straight_to_the_transition_to_hover():
    sup, t = in_traction()
    t = pulling(sup, t, TRACTION | {"position": (60.0, 0.0, 40.0)})
    low = TRACTION | {"position": (60.0, 0.0, 40.0), "tether_force": 0.0}
    for k in range(round(BREAK_TIME / DT) + 1):
        out = sup.update(SupervisorInputs(t=t + k * DT, **low))
    assert out.phase is Phase.TRANSITION_TO_HOVER and sup.abort_reason == "tether break"


def test_a_break_before_the_first_pull_is_found_by_the_overstretch():
    params = load_params()
    sup = Supervisor(params, Phase.TAKEOFF)
    start = start_point(params)
    at_start = math.dist(start, (0.0, 0.0, 0.0)) + params.low_force.extra_length
    hover = TRACTION | {"hovering": True, "in_tethered_flight": False, "tether_force": 0.0}
    sup.update(
        SupervisorInputs(t=0.0, **hover | {"position": (0.0, 0.0, 30.0), "velocity": (0,) * 3})
    )
    sup.update(
        SupervisorInputs(
            t=1.0, **hover | {"position": start, "velocity": (0,) * 3, "tether_length": at_start}
        )
    )
    assert sup.phase is Phase.TRANSITION_TO_GENERATION
    # the drone speeds off with nothing on it, the generation winch holds the drum: d grows past L
    t, outs = 1.0, []
    for k in range(round(6 / DT)):
        t += DT
        far = start[0] + 10.0 * k * DT, start[1], start[2]
        fields = hover | {"hovering": False, "position": far, "tether_length": at_start}
        out = sup.update(SupervisorInputs(t=t, **fields))
        outs.append((t, math.dist(far, (0.0, 0.0, 0.0)), out))
        if out.phase is not Phase.TRANSITION_TO_GENERATION:
            break
    t_hit, _, out = outs[-1]
    assert out.phase is Phase.TRANSITION_TO_HOVER and sup.abort_reason == "tether break"
    assert any("out on" in e for e in out.events), out.events
    first_far = next(t for t, d, _ in outs if d > reach(at_start) + OVERSTRETCH_MARGIN)
    assert OVERSTRETCH_TIME - 1e-9 <= t_hit - first_far < OVERSTRETCH_TIME + DT


def test_a_ground_tools_taut_force_reaches_the_break_watch_at_the_next_phase():
    """SUP_TAUT_MIN_F set to 120 N during the take-off: in the transition to generation a pull
    of 80 N no longer counts as the first pull, so the slack after it is no break."""
    params = load_params()
    start = start_point(params)
    at_start = math.dist(start, (0.0, 0.0, 0.0)) + params.low_force.extra_length
    hover = TRACTION | {"hovering": True, "in_tethered_flight": False, "tether_force": 0.0}
    hover |= {"velocity": (0.0,) * 3, "airspeed": 5.0}
    broken = {}
    for taut in (params.supervisor.taut_min_force, 120.0):
        sup = Supervisor(params, Phase.TAKEOFF)
        new = dataclasses.replace(
            params, supervisor=dataclasses.replace(params.supervisor, taut_min_force=taut)
        )
        sup.take_params(new)
        sup.update(SupervisorInputs(t=0.0, **hover | {"position": (0.0, 0.0, 30.0)}))
        at = hover | {"position": start, "tether_length": at_start}
        sup.update(SupervisorInputs(t=1.0, **at))
        assert sup.phase is Phase.TRANSITION_TO_GENERATION
        t = 1.0
        for k in range(round((2.0 * PULL_TIME + BREAK_TIME + 1.0) / DT)):
            t += DT
            force = 80.0 if k * DT < 2.0 * PULL_TIME else 0.0  # a pull, then slack
            sup.update(SupervisorInputs(t=t, **at | {"hovering": False, "tether_force": force}))
        broken[taut] = sup.tether_broken
    assert broken == {params.supervisor.taut_min_force: True, 120.0: False}


@pytest.mark.parametrize("strategy", ["rotation", "climb-descend"])
def test_a_traction_after_a_taut_reentry_is_watched_once_it_pulls(strategy):
    """A taut-tether reentry hands over to traction on its length and one pull: in climb-descend
    that pull was a snatch, and the tether went slack for 8 s, the traction then pulled again.
    That traction starts slack for the watch: the snatch and the slack are no break; once it
    has pulled for the pull time, the slack cue watches as in any traction."""
    sup, t = in_traction(strategy)
    end = TRACTION | {"tether_length": sup.params.supervisor.traction_end_length}
    assert sup.update(SupervisorInputs(t=t, **end)).phase is Phase.REENTRY
    back = TRACTION | {"tether_length": sup.params.supervisor.reentry_end_length}
    t += DT
    assert sup.update(SupervisorInputs(t=t, **back)).phase is Phase.TRACTION  # the snatch
    slack = back | {"tether_force": 0.0}
    for _ in range(round(2 * BREAK_TIME / DT)):
        t += DT
        sup.update(SupervisorInputs(t=t, **slack))
    assert sup.phase is Phase.TRACTION and not sup.tether_broken
    t = pulling(sup, t + DT, back) - DT  # the same instants as the loops around it
    outs = []
    for _ in range(round(BREAK_TIME / DT) + 1):
        t += DT
        outs.append(sup.update(SupervisorInputs(t=t, **slack)))
    assert sup.tether_broken and outs[-1].phase is not Phase.TRACTION
    assert sum(o.phase is Phase.TRACTION for o in outs) == round(BREAK_TIME / DT)


def test_the_first_traction_is_watched_once_it_pulls():
    """Entered from the transition to generation on one pull, which can be a snatch (free flight
    at 10 m/s: 234 N, then 8 s slack while the traction climbed on): a slack from its start is no
    break; once the tether has pulled for the pull time, a slack of the break time is."""
    sup, t = in_traction("rotation")
    slack = TRACTION | {"tether_force": 0.0}
    for _ in range(round(2 * BREAK_TIME / DT)):
        sup.update(SupervisorInputs(t=t, **slack))
        t += DT
    assert sup.phase is Phase.TRACTION and not sup.tether_broken
    t = pulling(sup, t)
    for _ in range(round(BREAK_TIME / DT) + 1):
        sup.update(SupervisorInputs(t=t, **slack))
        t += DT
    assert sup.tether_broken


def test_the_free_flight_reentry_flies_slack_without_a_break():
    sup, t = in_traction()
    end = TRACTION | {"tether_length": sup.params.supervisor.traction_end_length}
    assert sup.update(SupervisorInputs(t=t, **end)).phase is Phase.REENTRY
    slack = end | {"tether_force": 0.0, "in_tethered_flight": False}
    for k in range(1, round(10 / DT)):
        out = sup.update(SupervisorInputs(t=t + k * DT, **slack))
    assert out.phase is Phase.REENTRY and not sup.tether_broken


def brake_torques(force: float, reel_speed: float, n: int = 50) -> list[float]:
    station = WinchStation(PARAMS)
    station.set_mode(WinchMode.BRAKE)
    m = WinchMeasurement(300.0, reel_speed, force, (250.0, 0.0, 130.0), (0.0, 0.0, 0.0))
    return [station.update(m) for _ in range(n)]


def test_the_brake_stops_the_drum_and_never_reels_in():
    k_s = PARAMS.winch_control.reentry_speed_gain
    # an empty drum paying out at 2 m/s: brake with the speed gain (beta_f lambda' aside)
    torque = brake_torques(0.0, 2.0)[-1]
    friction = PARAMS.winch.friction * 2.0 / PARAMS.winch.radius
    assert torque == pytest.approx(k_s * 2.0 - friction)
    # reeling in at 1 m/s: drive it back towards standstill (negative torque pays out)
    assert brake_torques(0.0, -1.0)[-1] < 0.0
    # at rest it holds: no torque on an empty drum
    assert brake_torques(0.0, 0.0)[-1] == 0.0


def test_the_brake_yields_above_max_force():
    """A false detection with the drone still pulling: the brake holds at most max_force."""
    wc, r = PARAMS.winch_control, PARAMS.winch.radius
    torque = brake_torques(wc.max_force + 300.0, 0.0)[-1]
    assert torque == pytest.approx(wc.max_force * r - wc.force_limit_gain * 300.0)
    assert torque < (wc.max_force + 300.0) * r  # net torque pays out: the drum yields
