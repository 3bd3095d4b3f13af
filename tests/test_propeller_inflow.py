"""Rotors in axial inflow (propellers.zero_thrust_pitch, zero_torque_pitch): the plant's thrust and
shaft power against the law written out here, energy consistency, the parameter checks, and the
mixer's inverse against the plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from awe_core.params import ConfigError
from awe_core.propeller_inflow import best_propulsive_efficiency, rotor_speed_for_thrust
from firmware_py.mixer import ControlAllocator
from sim.plant import N_INPUT, RATES, ROTOR_CMD, ROTORS, VEL, D, Plant, initial_state
from tests.conftest import make_params

BARE = ("aero.enabled=false", "tether.enabled=false", "ground.enabled=false", "wind.speed=0")
PITCH, TORQUE_PITCH = 0.3, 0.6  # m per revolution
RPM = 2.0 * math.pi / 60.0
B = 1.1e-6 / RPM**2  # the paper's b and c in SI, written out (not taken from the code)
C = 2.04e-8 / RPM**2
INFLOW_SETS = (
    *BARE,
    f"propellers.zero_thrust_pitch={PITCH}",
    f"propellers.zero_torque_pitch={TORQUE_PITCH}",
)
INFLOW = make_params(*INFLOW_SETS)
PLANT = Plant(INFLOW)


def rotors_at(plant: Plant, speeds: np.ndarray, inflow: float, rates=(0.0, 0.0, 0.0)):
    """(total thrust [N], rotor shaft power [W]) of the rotors at steady ``speeds`` [rad/s],
    the level body flying through still air at ``inflow`` [m/s] along z_B."""
    x = initial_state(plant.params, position=(0.0, 0.0, 100.0), rotor_speeds=speeds)
    x[VEL] = (0.0, 0.0, inflow)
    x[RATES] = rates
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = speeds
    dx, diag = plant.derivative(x, u, 0.0)
    assert np.allclose(dx[ROTORS], 0.0)
    return diag[D["thrust"]], diag[D["rotor_power"]]


@pytest.mark.parametrize("inflow", [-5.0, 0.0, 10.0, 25.0, 40.0, 60.0])
def test_thrust_and_shaft_power_fall_linearly_with_the_advance_ratio(inflow):
    speeds = np.array([400.0, 600.0, 800.0, 1000.0])
    thrust, power = rotors_at(PLANT, speeds, inflow)
    n = speeds / (2.0 * math.pi)  # revolutions per second
    expected_thrust = np.sum(B * speeds**2 * (1.0 - inflow / (PITCH * n)))
    expected_power = np.sum(C * speeds**3 * (1.0 - inflow / (TORQUE_PITCH * n)))
    assert thrust == pytest.approx(expected_thrust, rel=1e-12)
    assert power == pytest.approx(expected_power, rel=1e-12)


def test_without_inflow_the_rotors_keep_the_papers_law():
    speeds = np.array([500.0, 550.0, 600.0, 650.0])
    paper = Plant(make_params(*BARE))
    for inflow in (0.0, 30.0):
        thrust, power = rotors_at(paper, speeds, inflow)
        assert thrust == pytest.approx(np.sum(B * speeds**2), rel=1e-12)
        assert power == pytest.approx(np.sum(C * speeds**3), rel=1e-12)
    # and with the pitches set, in hover (no inflow) nothing changes either
    assert rotors_at(PLANT, speeds, 0.0) == pytest.approx(rotors_at(paper, speeds, 0.0), rel=1e-12)


def test_the_thrust_vanishes_where_the_air_advances_one_pitch_per_revolution():
    w = 900.0
    thrust, _ = rotors_at(PLANT, np.full(4, w), PITCH * w / (2.0 * math.pi))
    assert abs(thrust) < 1e-9


def test_rolling_changes_each_rotors_inflow_by_its_lever_arm():
    """A roll rate P moves a rotor at y_B = +0.632 m along z_B at +0.632 P: its inflow grows and
    its thrust drops, the opposite rotor's rises: the rotors damp the roll."""
    w, p_rate = 800.0, 2.0
    speeds = np.full(4, w)
    thrust, _ = rotors_at(PLANT, speeds, 0.0, rates=(p_rate, 0.0, 0.0))
    n = w / (2.0 * math.pi)
    per_rotor = [B * w * w * (1.0 - (p_rate * y) / (PITCH * n)) for y in (0.632, -0.632)] * 2
    assert thrust == pytest.approx(sum(per_rotor), rel=1e-12)


def test_the_rotors_never_push_with_more_power_than_they_take():
    """T V <= shaft power wherever a rotor pushes, for the accepted pitches, on a dense grid; and
    the best efficiency on the grid is the closed form the parameter check uses."""
    best = 0.0
    for w in (300.0, 700.0, 1256.0):
        for inflow in np.linspace(0.1, PITCH * w / (2.0 * math.pi), 400, endpoint=False):
            thrust, power = rotors_at(PLANT, np.full(4, w), float(inflow))
            assert thrust * inflow <= power * (1.0 + 1e-12)
            best = max(best, thrust * inflow / power)
    assert best == pytest.approx(best_propulsive_efficiency(1.1e-6, 2.04e-8, PITCH, TORQUE_PITCH))
    assert 0.5 < best < 1.0


def test_pitches_that_would_make_energy_are_refused():
    # constant torque: efficiency b p / (8 pi c), 1 at p = 8 pi c / b = 0.466 m
    limit = 8.0 * math.pi * 2.04e-8 / 1.1e-6
    make_params(f"propellers.zero_thrust_pitch={0.99 * limit}")
    with pytest.raises(ConfigError, match=r"of up to 1\.0[0-9] \(must be <= 1\): lower zero_thr"):
        make_params(f"propellers.zero_thrust_pitch={1.02 * limit}")
    # a torque pitch only raises it: the advice is to raise that pitch or drop it
    with pytest.raises(ConfigError, match=r"raise zero_torque_pitch \(0: constant torque\)"):
        make_params("propellers.zero_thrust_pitch=0.3", "propellers.zero_torque_pitch=0.4")
    make_params("propellers.zero_thrust_pitch=0.3", "propellers.zero_torque_pitch=0.0")
    make_params("propellers.zero_thrust_pitch=0.3", "propellers.zero_torque_pitch=0.6")
    with pytest.raises(ConfigError, match=r"needs propellers\.zero_thrust_pitch"):
        make_params("propellers.zero_torque_pitch=0.6")


def test_rotor_speed_for_thrust_inverts_the_thrust_law():
    g = 2.0 * math.pi / PITCH
    for thrust in (0.0, 5.0, 40.0):
        for inflow in (-3.0, 0.0, 20.0):
            w = rotor_speed_for_thrust(thrust, inflow, B, g)
            assert B * w * (w - g * inflow) == pytest.approx(thrust, abs=1e-9)
            assert w >= max(g * inflow, 0.0)  # the pushing branch


@pytest.mark.parametrize("inflow", [0.0, 15.0, 35.0])
def test_the_mixer_gets_its_thrust_from_the_plant_in_inflow(inflow):
    """The allocator's rotor speeds make the commanded thrust in the plant at that inflow (no
    moment asked). At full thrust the most loaded rotor runs at its top speed, and the rotors
    give what they give at rest times 1 - g V / w_max (b w_max (w_max - g V) against b w_max^2)."""
    allocator = ControlAllocator(INFLOW)
    a = allocator.allocate(60.0, np.zeros(3), 0.0, inflow=inflow)
    thrust, _ = rotors_at(PLANT, a.rotor_speeds, inflow)
    assert a.thrust == pytest.approx(60.0)
    assert thrust == pytest.approx(60.0, rel=1e-9)
    w_max = 12000.0 * RPM
    top = allocator.allocate(1e4, np.zeros(3), 0.0, inflow=inflow)
    top_at_rest = allocator.allocate(1e4, np.zeros(3), 0.0, inflow=0.0)
    assert top.rotor_speeds.max() == pytest.approx(w_max, rel=1e-9)
    thrust, _ = rotors_at(PLANT, top.rotor_speeds, inflow)
    at_rest, _ = rotors_at(PLANT, top_at_rest.rotor_speeds, 0.0)
    assert top.thrust == pytest.approx(thrust, rel=1e-9)
    assert thrust == pytest.approx(at_rest * (1.0 - 2.0 * math.pi / PITCH * inflow / w_max))


def plant_yaw_moment(speeds: np.ndarray, rotor_speeds: np.ndarray, inflow: float) -> tuple:
    """(z_B moment [N m] of the plant's rotors, d/dt of their speeds) with the rotors at
    ``rotor_speeds`` commanded to ``speeds``, the level body at rest in B flying at ``inflow``."""
    x = initial_state(INFLOW, position=(0.0, 0.0, 100.0), rotor_speeds=rotor_speeds)
    x[VEL] = (0.0, 0.0, inflow)
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = speeds
    dx, _ = PLANT.derivative(x, u, 0.0)
    return (np.array(INFLOW.drone.inertia) @ dx[RATES])[2], dx[ROTORS]


@pytest.mark.parametrize("inflow", [15.0, 30.0])
def test_the_mixers_z_moment_is_the_plants_in_inflow(inflow):
    """In inflow a thrust difference turns into more reaction torque than c / b of it (c w (w -
    g_Q V) against b w (w - g_T V)): the allocator's rotor speeds make the commanded z_B moment
    in the plant, within 1 % (the paper's c / b map gives 19-41 % more here)."""
    allocator = ControlAllocator(INFLOW)
    for thrust in (20.0, 60.0):
        mean_speed = float(
            np.mean(allocator.allocate(thrust, np.zeros(3), 0.0, inflow=inflow).rotor_speeds)
        )
        for mz in (0.05, 0.2):
            a = allocator.allocate(
                thrust, np.array([0.0, 0.0, mz]), 0.0, inflow=inflow, mean_rotor_speed=mean_speed
            )
            assert a.moment_scale == 1.0 and a.thrust == pytest.approx(thrust)
            moment, _ = plant_yaw_moment(a.rotor_speeds, a.rotor_speeds, inflow)
            assert moment == pytest.approx(mz, rel=0.01)


def test_the_z_moment_map_stays_finite_with_the_rotors_at_rest():
    """Spooling up from rest (mean rotor speed 0) in a slight reverse inflow, with a constant
    torque (p_Q = 0, whose ratio would be 0 there): the map falls back to 1 and the allocation
    stays finite; at zero thrust it is 2 - p_T / p_Q."""
    for torque_pitch in (0.0, TORQUE_PITCH):
        params = make_params(*BARE, f"propellers.zero_thrust_pitch={PITCH}",
                             f"propellers.zero_torque_pitch={torque_pitch}")  # fmt: skip
        allocator = ControlAllocator(params)
        assert allocator.rotor_yaw_gain(0.0, -1.0) == 1.0
        a = allocator.allocate(60.0, np.array([0.0, 0.0, 0.1]), 0.0, inflow=-1.0)
        assert np.all(np.isfinite(a.rotor_speeds)) and a.thrust == pytest.approx(60.0)
        at_zero_thrust = 2.0 * math.pi / PITCH * 20.0  # rad/s, at 20 m/s
        r = PITCH / torque_pitch if torque_pitch > 0.0 else 0.0
        assert allocator.rotor_yaw_gain(at_zero_thrust, 20.0) == pytest.approx(2.0 - r)


def test_a_z_moment_step_in_inflow_is_delivered_as_asked():
    """The flight software's allocation, rotor-inertia shaping included, steps the rotors' share
    of a z_B moment at 25 m/s: the plant's rotors (motor lag, J_p w') deliver it from the first
    period on. The shaper's drag-torque slope is c (2 w - g_Q V) there; with the static 2 c w
    the first 0.4 s average 9 % too much, without the inflow map 28 %."""
    from firmware_py.flight_software import FlightSoftware
    from firmware_py.vehicle_state import VehicleState

    inflow, thrust, substeps = 25.0, 60.0, 16
    fsw = FlightSoftware(INFLOW)
    zero = np.zeros(3)
    state = VehicleState(0.0, np.array([0.0, 0.0, 100.0]), zero, zero, np.eye(3), zero,
                         np.array([0.0, 0.0, inflow]))  # fmt: skip
    # the surfaces take what they can at this dynamic pressure (the plant here has none): ask
    # for 0.2 N m beyond that, which the rotors must make
    qbar = 0.5 * INFLOW.environment.air_density * inflow**2
    rudder = fsw.allocator.surface_gain[2] * qbar
    speeds = fsw.allocator.allocate(thrust, zero, qbar, inflow=inflow).rotor_speeds
    delivered, asked = [], []
    for k in range(150):
        step = k >= 50
        out = fsw._output(state, thrust, zero, np.array([0.0, 0.0, rudder + 0.2 if step else 0.0]))
        share = (rudder + 0.2 if step else 0.0) - out.surfaces[2] * rudder
        for _ in range(substeps):
            moment, rates = plant_yaw_moment(out.rotor_speeds, speeds, inflow)
            speeds = speeds + rates * fsw.dt / substeps
            if step:
                delivered.append(moment)
                asked.append(share)
    assert np.allclose(asked, 0.2)
    assert np.mean(delivered[:substeps]) == pytest.approx(0.2, rel=0.02)  # the first period
    assert np.mean(delivered) == pytest.approx(0.2, rel=0.02)


def test_the_traction_is_flown_with_rotors_that_pay_for_their_push(tmp_path):
    """Into the first traction with the inflow law in the plant and the mixer: the figure of
    eight pulls the tether, and over the traction the rotors' shaft energy covers their push
    (the allocated thrust, which the mixer makes the plant's, times the airspeed): energy is
    conserved. With the paper's b w^2 the same 60 s push with 1.0 kW on 0.29 kW of shaft power
    (docs/model.md)."""
    from groundstation.supervisor import Phase
    from tests.test_stack import OVERRIDES
    from tools.closed_loop import run_in_process
    from tools.missions.pumping import PumpingMission
    from tools.run_folder import read_log

    params = make_params(
        *OVERRIDES,
        f"propellers.zero_thrust_pitch={PITCH}",
        f"propellers.zero_torque_pitch={TORQUE_PITCH}",
    )
    run_in_process(params, PumpingMission(params, False, max_time=60.0), tmp_path)
    log = {k: np.asarray(v) for k, v in read_log(tmp_path / "log.csv").items()}
    traction = log["phase"] == Phase.TRACTION
    assert traction.sum() > 100
    assert log["tether_force"][traction].max() > 100.0
    push = np.mean(log["thrust"][traction] * log["airspeed"][traction])
    shaft = np.mean(log["rotor_power"][traction])
    assert push > 200.0  # the rotors do push in this traction
    assert shaft > push


def test_the_plants_pitch_error_scales_both_pitches_and_is_checked():
    """plant_errors.rotor_pitch_scale: the plant's rotors have coarser pitches than the mixer
    designs on; the tree refuses a scale at which the plant's rotors would make energy."""
    scale = 1.1
    plant = Plant(make_params(*INFLOW_SETS, f"plant_errors.rotor_pitch_scale={scale}"))
    w, inflow = 900.0, 20.0
    thrust, power = rotors_at(plant, np.full(4, w), inflow)
    n = w / (2.0 * math.pi)
    assert thrust == pytest.approx(4 * B * w * w * (1.0 - inflow / (scale * PITCH * n)), rel=1e-12)
    assert power == pytest.approx(4 * C * w**3 * (1.0 - inflow / (scale * TORQUE_PITCH * n)))
    # 0.3 / 0.6 m has a best efficiency of 0.88: a 15 % coarser plant would be above 1
    with pytest.raises(ConfigError, match=r"plant_errors\.rotor_pitch_scale"):
        make_params(*INFLOW_SETS, "plant_errors.rotor_pitch_scale=1.15")
