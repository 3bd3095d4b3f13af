"""Force models of the plant: aerodynamic signs, rotor gyroscopics, wind, ground lift-off."""

from __future__ import annotations

import math

import numpy as np

from awe_core.frames import LEVEL_FLIGHT, dcm_to_quat, quat_to_dcm
from sim.plant import N_INPUT, QUAT, RATES, ROTOR_CMD, ROTORS, VEL, D, Plant, initial_state
from sim.wind import wind_velocity
from tests.conftest import make_params


def aero_plant(*extra: str) -> Plant:
    return Plant(
        make_params("wind.speed=0", "tether.enabled=false", "ground.enabled=false", *extra)
    )


def flying_state(plant: Plant, alpha: float, beta: float = 0.0, speed: float = 20.0):
    """Level-flight attitude, air-relative velocity at the given alpha, beta in B."""
    x = initial_state(plant.params, position=(0.0, 0.0, 50.0))
    x[QUAT] = dcm_to_quat(LEVEL_FLIGHT)
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    x[VEL] = speed * np.array([-sa * cb, sb, ca * cb])
    return x


def test_lift_is_perpendicular_to_the_flow_and_drag_opposes_it():
    plant = aero_plant()
    x = flying_state(plant, math.radians(8))
    _, diag = plant.derivative(x, np.zeros(N_INPUT), 0.0)
    f = np.array([diag[D["aero_fx"]], diag[D["aero_fy"]], diag[D["aero_fz"]]])
    v = x[VEL] / np.linalg.norm(x[VEL])
    qbar_s = 0.5 * 1.225 * 20.0**2 * 0.21
    assert math.isclose(-f @ v, qbar_s * diag[D["cD"]], rel_tol=1e-9)
    lift = f - (f @ v) * v
    assert lift[0] > 0  # towards the upper wing
    assert math.isclose(np.linalg.norm(lift), qbar_s * diag[D["cL"]], rel_tol=1e-9)
    assert math.isclose(diag[D["alpha"]], math.radians(8), abs_tol=1e-12)


def test_side_slip_gives_a_restoring_side_force_and_weathercock_yaw():
    plant = aero_plant()
    x = flying_state(plant, math.radians(5), beta=math.radians(6))
    _, diag = plant.derivative(x, np.zeros(N_INPUT), 0.0)
    assert diag[D["cS"]] < 0 and diag[D["aero_fy"]] < 0  # pushes back against the slip
    # nose yaws towards the relative wind: about -x_B positive, i.e. negative moment about x_B
    assert diag[D["aero_mx"]] < 0


def test_pitch_moment_is_statically_stable():
    plant = aero_plant()
    moments = []
    for alpha_deg in (0.0, 5.0, 10.0, 15.0):
        _, diag = plant.derivative(
            flying_state(plant, math.radians(alpha_deg)), np.zeros(N_INPUT), 0.0
        )
        moments.append(diag[D["aero_my"]])
    assert all(np.diff(moments) < 0)


def test_surface_moments_scale_with_dynamic_pressure():
    plant = aero_plant()
    u = np.zeros(N_INPUT)
    u[4:7] = (0.5, -0.5, 0.5)
    deltas = []
    for speed in (10.0, 20.0):
        x = flying_state(plant, 0.1, speed=speed)
        _, d0 = plant.derivative(x, np.zeros(N_INPUT), 0.0)
        _, d1 = plant.derivative(x, u, 0.0)
        deltas.append(np.array([d1[D[k]] - d0[D[k]] for k in ("aero_mx", "aero_my", "aero_mz")]))
    np.testing.assert_allclose(deltas[1], 4.0 * deltas[0], rtol=1e-9)
    assert np.all(np.abs(deltas[0]) > 0)


def rotors_without_forces(rotor_inertia: float):
    """Rigid body with spinning rotors whose thrust and drag torque are negligible."""
    return make_params(
        "aero.enabled=false",
        "tether.enabled=false",
        "ground.enabled=false",
        "wind.speed=0",
        "propellers.thrust_coeff=1e-30",
        "propellers.drag_coeff=1e-30",
        f"propellers.rotor_inertia={rotor_inertia}",
    )


def test_spinning_rotors_conserve_total_angular_momentum():
    """With thrust and drag switched off, rotor momentum h along z_B is internal: H^T (I w + h)."""
    params = rotors_without_forces(0.05)
    plant = Plant(params)
    w_rot = np.array([900.0, 900.0, 300.0, 300.0])
    x = initial_state(params, position=(0.0, 0.0, 0.0), rotor_speeds=w_rot)
    x[RATES] = (0.5, -0.3, 0.2)
    u = np.zeros(N_INPUT)
    u[ROTOR_CMD] = w_rot
    inertia = np.array(params.drone.inertia)
    h = np.array([0.0, 0.0, 0.05 * (900 + 900 - 300 - 300)])

    def total(state):
        return quat_to_dcm(state[QUAT]).T @ (inertia @ state[RATES] + h)

    l0 = total(x)
    for k in range(20):
        x = plant.step(x, u, float(k), 1000)
        np.testing.assert_allclose(total(x), l0, atol=1e-7 * np.linalg.norm(l0))
    np.testing.assert_allclose(x[ROTORS], w_rot)
    # and the gyroscopic term matters: without it the body would not precess like this
    no_h = rotors_without_forces(0.0)
    y = initial_state(no_h, position=(0.0, 0.0, 0.0), rotor_speeds=w_rot)
    y[RATES] = (0.5, -0.3, 0.2)
    y = Plant(no_h).step(y, u, 0.0, 20000)
    assert np.linalg.norm(y[RATES] - x[RATES]) > 0.05


def test_wind_shear_follows_the_power_law():
    args = (7.0, 0.14, 10.0, 1.0, 0.0, np.zeros((1, 7)))
    assert math.isclose(wind_velocity(0, 0, 10.0, 0, *args)[0], 7.0)
    assert math.isclose(wind_velocity(0, 0, 100.0, 0, *args)[0], 7.0 * 10**0.14)
    assert math.isclose(wind_velocity(0, 0, 0.2, 0, *args)[0], 7.0 * 0.1**0.14)  # held below 1 m


def test_turbulence_is_seeded_and_has_the_requested_intensity():
    def samples(seed):
        plant = Plant(
            make_params(
                f"wind.turbulence_seed={seed}",
                "wind.turbulence_intensity=0.1",
                "wind.turbulence_modes=256",
            )
        )
        C = plant.constants
        t = np.arange(0.0, 3000.0, 0.5)
        return np.array(
            [
                wind_velocity(40.0, 5.0, 100.0, ti, C.wind_speed, 0.0, 10.0, 1.0, C.sigma, C.modes)
                for ti in t
            ]
        )

    a, b, c = samples(1), samples(1), samples(2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert abs(np.mean(a[:, 0]) - 7.0) < 0.15
    assert abs(np.std(a[:, 0]) / 0.7 - 1.0) < 0.25  # one realisation over ~50 integral times


def test_drone_lifts_off_the_pad_above_trim_thrust():
    params = make_params("wind.speed=0")
    plant = Plant(params)
    x = initial_state(params)
    u = np.zeros(N_INPUT)
    from sim.propellers import hover_trim_speeds

    u[ROTOR_CMD] = hover_trim_speeds(params) * math.sqrt(1.2)  # 20 % more thrust
    x = plant.step(x, u, 0.0, 2000)
    assert x[2] > 1.0
    assert plant.diagnostics(x, u, 2.0)["ground_normal"] == 0.0
