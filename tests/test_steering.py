"""Tests of the steering-authority analysis (tools/steering.py).

Oracles are computed here from the paper's numbers (table radius_analysis_parameters: S = 0.21 m^2,
c_L = 1, m = 11 kg; rho = 1.225 kg/m^3, g = 9.81 m/s^2), not taken from the code under test.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from awe_core.params import load_params
from tools.steering import (
    radius_bottom,
    radius_parallel,
    radius_top,
    roll_centripetal_force,
    roll_limit_speed,
    roll_radius_parallel,
    steering_analysis,
    steering_command,
    yaw_centripetal_force,
    yaw_limit_speed,
    yaw_radius_parallel,
)

RHO = 1.225  # kg/m^3
G = 9.81  # m/s^2
S = 0.21  # m^2
CL = 1.0  # -
M = 11.0  # kg

R_PARALLEL = 2 * M / (RHO * S * CL)  # m, ~85.53
V_LIM = math.sqrt(2 * M * G / (RHO * S * CL))  # m/s, ~28.96
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def test_oracle_numbers_match_the_paper_table() -> None:
    assert abs(R_PARALLEL - 85.53) <= 1e-3 * 85.53  # 22 / 0.25725 = 85.52 m
    assert abs(V_LIM - 29.0) <= 0.05  # 28.96 m/s


def test_baseline_r_parallel_and_v_lim() -> None:
    result = steering_analysis(load_params())
    assert result["r_parallel_m"] == pytest.approx(85.53, rel=1e-3)
    assert result["r_parallel_m"] == pytest.approx(R_PARALLEL, rel=1e-12)
    assert result["v_lim_mps"] == pytest.approx(V_LIM, rel=1e-12)
    assert result["v_lim_mps"] == pytest.approx(29.0, abs=0.05)


def test_result_keys_and_json() -> None:
    result = steering_analysis(load_params())
    for key in ("r_parallel_m", "v_lim_mps", "speeds_mps", "r_top_m", "r_bottom_m", "extra"):
        assert key in result
    n = len(result["speeds_mps"])
    assert n == 60  # 1 ... 60 m/s in 1 m/s steps
    assert result["speeds_mps"][0] == 1.0
    assert result["speeds_mps"][-1] == 60.0
    assert len(result["r_top_m"]) == n
    assert len(result["r_bottom_m"]) == n
    json.dumps(result, allow_nan=False)  # strict JSON: no NaN, only null


def test_parallel_radius_is_speed_independent() -> None:
    v = np.linspace(0.5, 80.0, 50)
    force = yaw_centripetal_force(v, RHO, S, CL)
    np.testing.assert_allclose(force, 0.5 * RHO * S * CL * v**2, rtol=1e-12)
    np.testing.assert_allclose(radius_parallel(v, M, force), R_PARALLEL, rtol=1e-12)
    assert yaw_radius_parallel(M, RHO, S, CL) == pytest.approx(R_PARALLEL, rel=1e-12)


def test_top_and_bottom_bracket_the_parallel_radius() -> None:
    result = steering_analysis(load_params())
    r_par, v_lim = result["r_parallel_m"], result["v_lim_mps"]
    above = 0
    for v, top, bottom in zip(
        result["speeds_mps"], result["r_top_m"], result["r_bottom_m"], strict=True
    ):
        # oracle for the top of the loop
        assert top == pytest.approx(M * v**2 / (0.5 * RHO * S * CL * v**2 + M * G), rel=1e-12)
        if v > v_lim:
            above += 1
            assert bottom is not None
            assert top < r_par < bottom
            assert bottom == pytest.approx(M * v**2 / (0.5 * RHO * S * CL * v**2 - M * G), rel=1e-9)
        else:
            assert bottom is None
            assert top < r_par
    assert above == 32  # 29 ... 60 m/s


def test_r_bottom_is_none_below_v_lim() -> None:
    result = steering_analysis(load_params())
    pairs = zip(result["speeds_mps"], result["r_bottom_m"], strict=True)
    below = [b for v, b in pairs if v < V_LIM]
    assert len(below) == 28  # 1 ... 28 m/s
    assert all(b is None for b in below)


def test_radius_bottom_is_nan_at_and_below_v_lim() -> None:
    v = np.array([1.0, 10.0, V_LIM, V_LIM * 1.001, 40.0])
    r = radius_bottom(v, M, yaw_centripetal_force(v, RHO, S, CL), G)
    assert np.isnan(r[:3]).all()
    assert np.isfinite(r[3:]).all()
    assert (r[3:] > R_PARALLEL).all()


def test_high_speed_limit_is_r_parallel() -> None:
    v = 1.0e4
    force = yaw_centripetal_force(v, RHO, S, CL)
    assert float(radius_top(v, M, force, G)) == pytest.approx(R_PARALLEL, rel=1e-3)
    assert float(radius_bottom(v, M, force, G)) == pytest.approx(R_PARALLEL, rel=1e-3)
    # the same through the parameter tree
    params = load_params(
        overrides=["steering.speed_min=9999", "steering.speed_max=10000", "steering.speed_step=1"]
    )
    result = steering_analysis(params)
    assert result["speeds_mps"][-1] == 1.0e4
    assert result["r_top_m"][-1] == pytest.approx(R_PARALLEL, rel=1e-3)
    assert result["r_bottom_m"][-1] == pytest.approx(R_PARALLEL, rel=1e-3)


def test_monotonic_approach_to_the_asymptote() -> None:
    result = steering_analysis(load_params())
    top = np.array(result["r_top_m"])
    bottom = np.array([b for b in result["r_bottom_m"] if b is not None])
    assert (np.diff(top) > 0).all()  # top grows towards r_parallel
    assert (np.diff(bottom) < 0).all()  # bottom falls towards r_parallel


def test_doubling_lateral_surface() -> None:
    result = steering_analysis(load_params())
    by_factor = {f["factor"]: f for f in result["extra"]["surface_factors"]}
    assert set(by_factor) == {1.0, 2.0, 4.0}
    for k in (1.0, 2.0, 4.0):
        assert by_factor[k]["lateral_surface_m2"] == pytest.approx(k * S)
        assert by_factor[k]["r_parallel_m"] == pytest.approx(R_PARALLEL / k, rel=1e-12)
        assert by_factor[k]["v_lim_mps"] == pytest.approx(V_LIM / math.sqrt(k), rel=1e-12)
    # the same with the lateral surface itself doubled
    doubled = steering_analysis(load_params(overrides=["steering.lateral_surface=0.42"]))
    assert doubled["r_parallel_m"] == pytest.approx(result["r_parallel_m"] / 2, rel=1e-12)
    assert doubled["v_lim_mps"] == pytest.approx(result["v_lim_mps"] / math.sqrt(2), rel=1e-12)
    assert doubled["r_parallel_m"] == pytest.approx(R_PARALLEL / 2, rel=1e-12)


def test_set_override_changes_the_result() -> None:
    base = steering_analysis(load_params())
    heavy = steering_analysis(load_params(overrides=["steering.mass=22"]))
    assert heavy["r_parallel_m"] == pytest.approx(2 * base["r_parallel_m"], rel=1e-12)
    assert heavy["r_parallel_m"] == pytest.approx(2 * R_PARALLEL, rel=1e-12)
    assert heavy["v_lim_mps"] == pytest.approx(math.sqrt(2) * V_LIM, rel=1e-12)
    assert heavy["extra"]["inputs"]["mass_kg"] == 22.0


def test_roll_based_values() -> None:
    phi = 30.0  # deg, the parameter default
    sin_phi = 0.5
    assert roll_radius_parallel(M, RHO, S, CL, phi) == pytest.approx(
        2 * M / (RHO * S * CL * sin_phi), rel=1e-12
    )
    assert roll_limit_speed(M, G, RHO, S, CL, phi) == pytest.approx(
        math.sqrt(2 * M * G / (RHO * S * CL * sin_phi)), rel=1e-12
    )
    v = np.array([5.0, 20.0])
    np.testing.assert_allclose(
        roll_centripetal_force(v, RHO, S, CL, phi), 0.5 * RHO * S * CL * sin_phi * v**2, rtol=1e-12
    )
    roll = steering_analysis(load_params())["extra"]["roll"]
    assert roll["r_parallel_m"] == pytest.approx(2 * R_PARALLEL, rel=1e-12)
    assert roll["v_lim_mps"] == pytest.approx(math.sqrt(2) * V_LIM, rel=1e-12)
    # a 90 deg bank makes roll-based equal to yaw-based with the same surface and coefficient
    assert roll_radius_parallel(M, RHO, S, CL, 90.0) == pytest.approx(R_PARALLEL, rel=1e-12)


def test_functions_are_vectorised() -> None:
    v = np.linspace(1.0, 60.0, 7)
    f = yaw_centripetal_force(v, RHO, S, CL)
    for func in (radius_top, radius_bottom):
        out = func(v, M, f, G)
        assert out.shape == v.shape
        for i in range(v.size):
            scalar = func(float(v[i]), M, float(f[i]), G)
            np.testing.assert_equal(float(scalar), out[i])
    assert yaw_limit_speed(M, G, RHO, S, CL) == pytest.approx(V_LIM, rel=1e-12)


def test_steering_command_writes_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_dir = tmp_path / "nested" / "out"
    result = steering_command(load_params(), out_dir, as_json=True)
    assert capsys.readouterr().out == ""  # stdout left to the caller's JSON
    names = ("steering_radius_vs_speed.png", "steering_surface_sensitivity.png", "steering.json")
    for name in names:
        assert (out_dir / name).is_file()
    for name in names[:2]:
        data = (out_dir / name).read_bytes()
        assert len(data) > 1000
        assert data[:8] == PNG_SIGNATURE
    saved = json.loads((out_dir / "steering.json").read_text())
    assert saved == result
    assert saved["r_parallel_m"] == pytest.approx(R_PARALLEL, rel=1e-12)
    assert saved["v_lim_mps"] == pytest.approx(V_LIM, rel=1e-12)


def test_steering_command_human_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    steering_command(load_params(), tmp_path, as_json=False)
    text = capsys.readouterr().out
    assert f"{R_PARALLEL:.2f}" in text  # 85.52
    assert "28.96" in text
