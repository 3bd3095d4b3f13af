"""Plant faults in whole flights, in-process (issue 8's done-means; docs/reliability.md).

One-cycle pumping missions (free-flight reentry) with a shorter traction (the tether reels out from
about 283 m to supervisor.traction_end_length = 330 m): flights are deterministic, and a reference
run of this set-up enters TRACTION at 67.2 s and leaves it at about 95 s, so faults injected a few
seconds after 67 s hit the traction; each test checks that from the supervisor's phase log.

* a +5 m/s 1-cosine gust (8 s) during traction: the mission completes, no tether overload;
* a +8 m/s gust: the tether force stays below the breaking force (the margin; flown to the end of
  the traction only, to save test time);
* a tether break during traction: the supervisor detects it, aborts with "tether break", brakes
  the drum, and the drone flies back and lands on the pad, disarmed;
* a tether break in the transition to generation, before the tether first pulls: the overstretch
  cue finds it and the drone lands (without it the drone flew off downwind in taut-tether flight,
  1.1 km from the ground station after 135 s).

The supervisor's two cues (slack force, overstretch) are tested one by one on synthetic states in
tests/test_tether_break.py.
"""

from __future__ import annotations

import numpy as np

from awe_core.params import Params
from groundstation.supervisor import Phase, WinchMode
from tests.conftest import make_params
from tools.closed_loop import ClosedLoop
from tools.missions.pumping import PumpingMission

SHORT = ("supervisor.cycles=1", "supervisor.traction_end_length=330")
GUST_START, GUST_DURATION = 70.0, 8.0  # s: 2.8 s into the traction, over by its middle
BREAK_TIME = 72.0  # s, 4.8 s into the traction
EARLY_BREAK_TIME = 64.0  # s, 1 s into TRANSITION_TO_GENERATION (63.0-67.2 s), still slack


class Flight:
    """A mission flown to its end, with the truth sampled at every controller instant."""

    def __init__(self, params: Params, max_time: float = 400.0) -> None:
        self.params = params
        self.mission = PumpingMission(params, progress=False, max_time=max_time)
        self.events: list[str] = []  # what the operator is told (STATUSTEXT)
        update = self.mission.update

        def recorded(inputs):
            out = update(inputs)
            self.events += out.events
            return out

        self.mission.update = recorded  # type: ignore[method-assign]
        self.loop = ClosedLoop(params, mission=self.mission)
        rows = []
        while self.loop.tick():
            d = self.loop.sim.diagnostics()
            rows.append((self.loop.t, d["tether_force"], d["reel_speed"], d["tether_length"]))
        self.t, self.force, self.reel_speed, self.length = np.array(rows).T
        self.summary = self.mission.summary()

    def phase_at(self, t: float) -> Phase:
        for record in self.mission.supervisor.phase_log:
            if record.start <= t and (record.end is None or t < record.end):
                return record.phase
        raise AssertionError(f"no phase at {t} s")

    def phase_start(self, phase: Phase) -> float:
        return next(r.start for r in self.mission.supervisor.phase_log if r.phase is phase)


def gust_flight(amplitude: float, max_time: float = 400.0) -> Flight:
    return Flight(
        make_params(
            *SHORT,
            f"faults.gust_amplitude={amplitude}",
            f"faults.gust_start={GUST_START}",
            f"faults.gust_duration={GUST_DURATION}",
        ),
        max_time,
    )


def assert_gust_hit_traction(f: Flight) -> None:
    for t in (GUST_START, GUST_START + GUST_DURATION / 2, GUST_START + GUST_DURATION):
        assert f.phase_at(t) is Phase.TRACTION, t


def test_a_5_m_s_gust_in_traction_overloads_nothing_and_the_mission_completes():
    f = gust_flight(5.0)
    assert_gust_hit_traction(f)
    s = f.summary
    assert s["completed"] and s["landed"], s["failure"]
    assert s["abort_reason"] is None and s["completed_cycles"] == 1
    assert s["touchdown_distance_m"] < 2.0 and s["touchdown_speed_mps"] < 0.5
    breaking = f.params.tether.breaking_force
    assert f.force.max() < f.params.winch_control.max_force < breaking  # 536 N measured
    assert not f.loop.fsw.armed


def test_an_8_m_s_gust_stays_below_the_breaking_force():
    f = gust_flight(8.0, max_time=100.0)  # the traction ends at about 95 s
    assert_gust_hit_traction(f)
    assert f.phase_at(f.t[-1]) is Phase.REENTRY  # the whole traction was flown
    assert f.summary["abort_reason"] is None
    assert f.force.max() < f.params.tether.breaking_force  # 675 N measured


def test_a_tether_break_in_traction_ends_with_the_drone_landed_on_the_pad():
    f = Flight(make_params(*SHORT, f"faults.tether_break_time={BREAK_TIME}"))
    s, sup = f.summary, f.mission.supervisor
    assert f.phase_at(BREAK_TIME) is Phase.TRACTION
    assert s["abort_reason"] == "tether break" and sup.tether_broken
    assert f.events.count("Tether break: landing") == 1
    # detected by the overstretch cue (measured 1.2 s: the drone, released, flies out past the
    # tether's reach), before the slack cue's failsafe.tether_break_time
    abort = next(r.start for r in sup.phase_log if r.start > BREAK_TIME)
    delay = abort - BREAK_TIME
    assert 0.25 <= delay <= f.params.failsafe.tether_break_time + 0.05, delay
    assert np.all(f.force[f.t >= BREAK_TIME] == 0.0)
    # landed and disarmed on the pad within a bound
    assert s["completed"] and s["landed"], s["failure"]
    assert s["touchdown_distance_m"] < 2.0 and s["touchdown_speed_mps"] < 0.5
    assert f.t[-1] - BREAK_TIME < 200.0  # measured 146 s, most of it hovering back 300 m
    assert not f.loop.fsw.armed
    # the winch brakes from the abort on: the drum stops within 1 s and the tether stays put
    assert f.mission.output is not None and f.mission.output.winch_mode is WinchMode.BRAKE
    stopped = f.t >= abort + 1.0
    assert np.max(np.abs(f.reel_speed[stopped])) < 0.01
    assert np.ptp(f.length[stopped]) < 0.05
    # and the winch did not reel the empty line in at speed in the 2 s before the abort either
    assert np.min(f.reel_speed[f.t >= BREAK_TIME]) > -1.0


def test_a_tether_break_before_the_first_pull_is_found_and_the_drone_lands():
    f = Flight(make_params(*SHORT, f"faults.tether_break_time={EARLY_BREAK_TIME}"))
    s, sup = f.summary, f.mission.supervisor
    assert f.phase_at(EARLY_BREAK_TIME) is Phase.TRANSITION_TO_GENERATION
    assert s["abort_reason"] == "tether break" and sup.tether_broken
    names = [r.phase for r in sup.phase_log]
    assert Phase.TRACTION not in names  # it never pulled
    abort = next(r.start for r in sup.phase_log if r.start > EARLY_BREAK_TIME)
    assert abort - EARLY_BREAK_TIME < 6.0  # measured 4.7 s: d passes L (1 + eps_max) + 3 m
    # landed and disarmed on the pad (measured: 160 s after the break, 0.06 m)
    assert s["completed"] and s["landed"], s["failure"]
    assert s["touchdown_distance_m"] < 2.0 and s["touchdown_speed_mps"] < 0.5
    assert f.t[-1] - EARLY_BREAK_TIME < 200.0
    assert not f.loop.fsw.armed
    assert np.max(np.abs(f.reel_speed[f.t >= abort + 1.0])) < 0.01
