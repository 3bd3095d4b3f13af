"""Control allocation against the plant's own force and moment computation."""

from __future__ import annotations

import numpy as np
from hypothesis import assume, given
from hypothesis import strategies as st

from firmware_py.mixer import ControlAllocator
from sim.plant import N_INPUT, RATES, ROTOR_CMD, ROTORS, D, Plant, initial_state
from tests.conftest import make_params

PARAMS = make_params(
    "aero.enabled=false", "tether.enabled=false", "ground.enabled=false", "wind.speed=0"
)
PLANT = Plant(PARAMS)
ALLOCATOR = ControlAllocator(PARAMS)
INERTIA = np.array(PARAMS.drone.inertia)


def plant_wrench(rotor_speeds: np.ndarray) -> np.ndarray:
    """[thrust, M_x, M_y, M_z] the plant produces at steady rotor speeds, body at rest."""
    x = initial_state(PARAMS, position=(0.0, 0.0, 0.0), rotor_speeds=rotor_speeds)
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = rotor_speeds
    dx, diag = PLANT.derivative(x, u, 0.0)
    assert np.allclose(dx[ROTORS], 0.0)
    return np.r_[diag[D["thrust"]], INERTIA @ dx[RATES]]


def paper_allocation_matrix() -> np.ndarray:
    """[U1, M_x, M_y, M_z] = A w^2 [w in rad/s] from the paper's rotor positions and coefficients."""
    b, c = 1.1e-6 * (60 / (2 * np.pi)) ** 2, 2.04e-8 * (60 / (2 * np.pi)) ** 2
    x = np.array([-0.395, 0.585, -0.395, 0.585])
    y = np.array([0.632, -0.632, -0.632, 0.632])
    return np.vstack([b * np.ones(4), b * y, -b * x, -c * np.array([1, 1, -1, -1])])


@given(
    st.floats(60.0, 250.0),
    st.floats(-8.0, 8.0),
    st.floats(-8.0, 8.0),
    st.floats(-1.0, 1.0),
)
def test_allocation_then_plant_gives_back_the_command(thrust, mx, my, mz):
    # unsaturated commands only, judged from the paper's geometry (not from the allocator)
    w2 = np.linalg.solve(paper_allocation_matrix(), [thrust, mx, my, mz])
    assume(np.all(w2 > 0) and np.all(w2 < (12000 * 2 * np.pi / 60) ** 2))
    a = ALLOCATOR.allocate(thrust, np.array([mx, my, mz]), 0.0)
    assert a.moment_scale == 1.0 and abs(a.thrust - thrust) < 1e-9
    np.testing.assert_allclose(
        plant_wrench(a.rotor_speeds), [thrust, mx, my, mz], rtol=1e-6, atol=1e-6
    )


def test_saturation_keeps_tilt_moments_before_thrust():
    w_max = 12000 * 2 * np.pi / 60
    moment = np.array([0.0, 40.0, 0.0])
    a = ALLOCATOR.allocate(600.0, moment, 0.0)  # more thrust than the rotors have with this moment
    wrench = plant_wrench(a.rotor_speeds)
    np.testing.assert_allclose(wrench[1:], moment, atol=1e-6)
    assert wrench[0] < 600.0 - 1.0
    assert np.all(a.rotor_speeds <= w_max + 1e-9) and np.all(a.rotor_speeds >= 0)
    # and at low thrust the thrust is raised rather than the moment dropped
    b = ALLOCATOR.allocate(5.0, moment, 0.0)
    np.testing.assert_allclose(plant_wrench(b.rotor_speeds)[1:], moment, atol=1e-6)
    assert b.thrust > 5.0


def test_thrust_raised_for_tilt_moments_only_as_far_as_they_need():
    # at low thrust a tilt moment needs more thrust, and a large yaw demand would take all the
    # thrust there is: the thrust stops where the tilt moments fit (yaw comes last)
    tilt = np.array([0.0, 40.0])
    a = ALLOCATOR.allocate(5.0, np.array([*tilt, 30.0]), 0.0)
    # oracle: the lowest thrust at which every rotor's w^2 for [U1, tilt, 0] is >= 0
    A_inv = np.linalg.inv(paper_allocation_matrix())
    per_thrust, per_tilt = A_inv[:, 0], A_inv[:, 1:3] @ tilt
    lowest = max(-per_tilt / per_thrust)
    assert lowest > 5.0
    wrench = plant_wrench(a.rotor_speeds)
    np.testing.assert_allclose(wrench[:3], [lowest, *tilt], rtol=1e-6, atol=1e-6)
    assert abs(wrench[3]) < 30.0 and a.moment_scale < 1.0


def test_yaw_moment_gives_way_first():
    moment = np.array([3.0, -5.0, 50.0])  # far more yaw than drag torques can make
    a = ALLOCATOR.allocate(110.0, moment, 0.0)
    wrench = plant_wrench(a.rotor_speeds)
    np.testing.assert_allclose(wrench[[0, 1, 2]], [110.0, 3.0, -5.0], atol=1e-6)
    assert 0.0 < wrench[3] < 50.0 and a.moment_scale < 1.0


def test_surfaces_carry_the_moments_first_in_flight():
    qbar = 0.5 * 1.225 * 28.0**2
    moment = np.array([2.0, -1.0, 1.5])
    a = ALLOCATOR.allocate(20.0, moment, qbar)
    assert np.all(np.abs(a.surfaces) < 1.0)
    wrench = plant_wrench(a.rotor_speeds)
    np.testing.assert_allclose(wrench[1:], 0.0, atol=1e-9)  # rotors add nothing
    # the plant's surface moments deliver the command
    params = make_params("tether.enabled=false", "ground.enabled=false", "wind.speed=0")
    plant = Plant(params)
    from awe_core.frames import LEVEL_FLIGHT, dcm_to_quat

    x = initial_state(params, position=(0.0, 0.0, 50.0))
    x[9:13] = dcm_to_quat(LEVEL_FLIGHT)
    x[3:6] = (0.0, 0.0, 28.0)
    u0 = np.zeros(N_INPUT)
    u1 = u0.copy()
    u1[4:7] = a.surfaces
    _, d0 = plant.derivative(x, u0, 0.0)
    _, d1 = plant.derivative(x, u1, 0.0)
    delivered = [d1[D[k]] - d0[D[k]] for k in ("aero_mx", "aero_my", "aero_mz")]
    np.testing.assert_allclose(delivered, moment, rtol=1e-9)


def _admits_a_thrust(fixed: list[float], scaled: list[float], s: float) -> bool:
    lo, hi = ALLOCATOR._thrust_interval(
        [f + s * g for f, g in zip(fixed, scaled, strict=True)], ALLOCATOR.w2_max
    )
    return lo <= hi


w2 = st.floats(-0.6, 1.2).map(lambda r: r * ALLOCATOR.w2_max)


@given(st.lists(w2, min_size=4, max_size=4), st.lists(w2, min_size=4, max_size=4))
def test_largest_feasible_scale_is_the_top_of_the_feasible_interval(fixed, scaled):
    """Oracle: a dense scan of s in [0, 1] with the thrust interval itself. The answer admits a
    thrust and, below 1, no s more than 1e-6 above it does; 0 when no s admits one."""
    s = ALLOCATOR._largest_feasible_scale(fixed, scaled, None, ALLOCATOR.w2_max)
    grid = np.linspace(0.0, 1.0, 2001).tolist()
    feasible = [x for x in grid if _admits_a_thrust(fixed, scaled, x)]
    if not feasible:
        assert s == 0.0 or _admits_a_thrust(fixed, scaled, s)  # a sliver between grid points
        return
    assert _admits_a_thrust(fixed, scaled, s)
    assert s >= max(feasible) - 1e-6
    if s < 1.0:
        assert not _admits_a_thrust(fixed, scaled, min(1.0, s + 1e-6))
