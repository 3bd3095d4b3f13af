"""The traction limit (tools/traction_limit.py) against oracles outside it: the brute-force optimum
of a kite's apparent-wind triangle over the table and the reel-out speed, Loyd's scaling with the
wind along the tether, and the lumped tether-drag law's own symmetry."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from awe_core.params import load_params
from sim.aero_tables import load_aero_tables
from sim.plant import Plant
from tests.test_cli import awe_sitl
from tools.traction_limit import (
    flown_traction,
    longest_tether_for,
    traction_limit,
    traction_limit_analysis,
    wind_at_drone,
)

EL_15 = math.radians(15.0)


def _brute_force(
    params, wind: float, elevation: float, length: float
) -> tuple[float, float, float]:
    """max over the table's angles of attack (side-slip 0) and over reel-out speeds of F v_r, with
    F = 1/2 rho S sqrt(C_L^2 + C_D^2) v_a^2 and v_a = (u - v_r) sqrt(1 + E^2) (the kite flies
    crosswind at E times the wind it sees along the tether): (power, force, alpha in deg)."""
    tables = load_aero_tables()
    t, rho, s = params.tether, params.environment.air_density, params.drone.wing_surface
    beta = int(np.argmin(np.abs(tables.beta)))
    u = wind * math.cos(elevation)
    v_r = np.linspace(0.0, u, 30001)
    best = (-1.0, 0.0, 0.0)
    for i, alpha in enumerate(tables.alpha):
        c_l = tables.cL[i, beta]
        c_d = tables.cD[i, beta] + t.drag_factor * t.drag_coeff * t.diameter * length / s
        if c_l <= 0.0:
            continue
        v_a = (u - v_r) * math.sqrt(1.0 + (c_l / c_d) ** 2)
        force = 0.5 * rho * s * math.hypot(c_l, c_d) * v_a**2
        k = int(np.argmax(force * v_r))
        if force[k] * v_r[k] > best[0]:
            best = (force[k] * v_r[k], force[k], math.degrees(alpha))
    return best


@pytest.mark.parametrize("length", [0.0, 280.0, 360.0])
def test_the_bound_is_the_brute_force_optimum_of_the_apparent_wind_triangle(length):
    params = load_params()
    limit = traction_limit(params, 7.0, EL_15, length)
    power, force, alpha = _brute_force(params, 7.0, EL_15, length)
    assert limit.power_w == pytest.approx(power, rel=1e-6)
    assert limit.force_n == pytest.approx(force, rel=1e-3)  # the grid's v_r step
    assert limit.alpha_deg == pytest.approx(alpha, abs=1e-9)
    assert limit.reel_out_mps == pytest.approx(7.0 * math.cos(EL_15) / 3.0)


def test_without_tether_the_glide_ratio_is_the_airframes_and_the_bound_falls_with_length():
    params = load_params()
    tables = load_aero_tables()
    bare = traction_limit(params, 7.0, EL_15, 0.0)
    i = int(np.argmin(np.abs(tables.alpha - math.radians(bare.alpha_deg))))
    j = int(np.argmin(np.abs(tables.beta)))
    assert bare.tether_drag_coeff == 0.0
    assert bare.glide_ratio == pytest.approx(tables.cL[i, j] / tables.cD[i, j], rel=1e-12)
    powers = [traction_limit(params, 7.0, EL_15, L).power_w for L in range(0, 501, 50)]
    assert all(a > b for a, b in itertools.pairwise(powers))


def test_the_paper_law_at_a_length_is_the_plant_law_at_half_of_it():
    """f c_D,l d L / S: the paper's f = 1/8 at L is the plant's 1/4 at L / 2."""
    params = load_params()
    assert params.tether.drag_factor == 0.25
    paper = traction_limit(params, 7.0, EL_15, 300.0, drag_factor=1.0 / 8.0)
    plant = traction_limit(params, 7.0, EL_15, 150.0)
    assert paper.power_w == pytest.approx(plant.power_w, rel=1e-12)
    assert paper.tether_drag_coeff == pytest.approx(plant.tether_drag_coeff, rel=1e-12)


def test_the_bound_scales_with_the_cube_of_the_wind_along_the_tether():
    params = load_params()
    base = traction_limit(params, 7.0, 0.0, 280.0)
    double = traction_limit(params, 14.0, 0.0, 280.0)
    tilted = traction_limit(params, 7.0, math.radians(30.0), 280.0)
    assert double.power_w == pytest.approx(8.0 * base.power_w, rel=1e-12)
    assert double.force_n == pytest.approx(4.0 * base.force_n, rel=1e-12)
    assert tilted.power_w == pytest.approx(math.cos(math.radians(30.0)) ** 3 * base.power_w)
    assert double.alpha_deg == tilted.alpha_deg == base.alpha_deg  # the best C_L E^2 is kept


def test_the_longest_tether_for_a_power_inverts_the_bound():
    params = load_params()
    length = longest_tether_for(params, 908.6, 7.0, EL_15)
    assert 0.0 < length < params.tether.max_length
    assert traction_limit(params, 7.0, EL_15, length).power_w >= 908.6
    assert traction_limit(params, 7.0, EL_15, length + 0.02).power_w < 908.6
    assert longest_tether_for(params, 1e7, 7.0, EL_15) == 0.0  # not even without a tether
    assert longest_tether_for(params, 1.0, 7.0, EL_15) == params.tether.max_length


@pytest.mark.parametrize(
    ("wind", "elevation", "length", "message"),
    [(0.0, 0.2, 100.0, "wind speed"), (7.0, math.pi / 2, 100.0, "elevation"),
     (7.0, 0.2, -1.0, "tether length")],
)  # fmt: skip
def test_bad_conditions_are_refused(wind, elevation, length, message):
    with pytest.raises(ValueError, match=message):
        traction_limit(load_params(), wind, elevation, length)


def _in_process(capsys, *args: str) -> tuple[int, str, str]:
    """The command through tools.cli.main in this process: (exit code, stdout, stderr)."""
    from tools.cli import main

    rc = main(["traction-limit", *args])
    captured = capsys.readouterr()
    return rc, captured.out, captured.err


def test_the_command_writes_its_figure_and_json_and_prints_them(tmp_path, capsys):
    proc = awe_sitl(
        "traction-limit", "--out", str(tmp_path / "t"), "--json", "--wind", "9", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["wind_speed_mps"] == 9.0
    rows = {(r["tether_length_m"], r["drag_law"]): r for r in result["at_wind"]}
    params = load_params()
    expected = traction_limit(params, 9.0, EL_15, params.supervisor.reentry_end_length)
    assert rows[(params.supervisor.reentry_end_length, "model")]["power_w"] == expected.power_w
    png = (tmp_path / "t" / "traction_limit.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000
    assert json.loads((tmp_path / "t" / "traction_limit.json").read_text()) == result

    rc, out, err = _in_process(capsys, "--out", str(tmp_path / "u"))
    assert rc == 0, err
    assert "needs a tether of at most" in out and "written to" in err


def test_the_command_refuses_an_elevation_outside_the_quarter_circle(tmp_path, capsys):
    rc, _, err = _in_process(capsys, "--out", str(tmp_path / "t"), "--elevation", "95")
    assert rc == 2
    assert "elevation must be in [0, 90) deg, got 95" in err
    assert not (tmp_path / "t").exists()


def test_parameters_without_a_tether_are_refused(tmp_path, capsys):
    rc, out, err = _in_process(
        capsys, "--out", str(tmp_path / "t"), "--set", "tether.enabled=false"
    )
    assert rc == 2 and out == ""
    assert "tether.enabled is false" in err
    assert not (tmp_path / "t").exists()


def test_a_table_without_lift_is_refused():
    params = load_params()
    C = Plant(params).constants
    with pytest.raises(ValueError, match="no angle of attack gives lift"):
        traction_limit(params, 7.0, EL_15, 100.0, constants=C._replace(cL=-np.abs(C.cL)))


def _sweep_folder(tmp_path, rows) -> Path:
    """A sweep output folder holding only its run table, written by the sweep's own writer."""
    from tools.sweep_command import write_table

    folder = tmp_path / "sweep"
    folder.mkdir()
    write_table(rows, folder)
    return folder


def _run(strategy: str, wind: float, traction: float) -> dict:
    return {"run_id": f"r{wind:g}{traction:g}", "strategy": strategy, "wind": wind,
            "completed": True, "mean_traction_power_w": traction, "mean_cycle_power_w": 0.5}  # fmt: skip


def test_a_sweeps_traction_is_set_beside_the_bound_at_the_traction_start(tmp_path, capsys):
    folder = _sweep_folder(
        tmp_path,
        [_run("free-flight", 7.0, 270.0), _run("free-flight", 7.0, 290.0),
         _run("free-flight", 9.0, 437.0), _run("rotation", 7.0, float("nan"))],
    )  # fmt: skip
    flown = flown_traction(folder)
    assert flown == {"free-flight": [(7.0, 280.0), (9.0, 437.0)]}  # each wind's mean; NaN left out
    assert flown_traction(folder / "sweep.parquet") == flown
    params = load_params()
    rows = traction_limit_analysis(params, flown=flown)["flown"]
    start = params.supervisor.reentry_end_length
    for r, (wind, power) in zip(rows, flown["free-flight"], strict=True):
        bound = traction_limit(params, wind, EL_15, start).power_w
        assert r["bound_at_traction_start_w"] == bound
        assert r["share_of_bound"] == pytest.approx(power / bound, rel=1e-12)
    assert traction_limit_analysis(params)["flown"] == []

    rc, out, err = _in_process(capsys, "--out", str(tmp_path / "t"), "--sweep", str(folder))
    assert rc == 0, err
    assert "flown traction, free-flight" in out and "7 m/s 280 W" in out


def test_a_folder_without_a_sweep_table_is_refused(tmp_path, capsys):
    rc, _, err = _in_process(capsys, "--out", str(tmp_path / "t"), "--sweep", str(tmp_path))
    assert rc == 2
    assert "no sweep.parquet (give an awe-sitl sweep output folder)" in err
    assert not (tmp_path / "t").exists()
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"x": [1.0]}), tmp_path / "sweep.parquet")  # not a run table
    rc, _, err = _in_process(capsys, "--out", str(tmp_path / "t"), "--sweep", str(tmp_path))
    assert rc == 2 and "not an awe-sitl sweep table" in err


SHEAR = ("wind.shear_exponent=0.14", "wind.reference_height=10", "wind.min_height=1")


def test_with_shear_each_length_gets_the_wind_at_its_height():
    """The bound of each length is Loyd's at the power law's wind at L sin(theta): its ratio to
    the uniform wind's bound is that wind's ratio cubed (E does not depend on the wind)."""
    sheared, uniform = load_params(overrides=SHEAR), load_params()
    assert wind_at_drone(sheared, 7.0, EL_15, 0.0) == pytest.approx(7.0 * 0.1**0.14)  # 1 m
    sheared_rows = traction_limit_analysis(sheared)["at_wind"]
    uniform_rows = traction_limit_analysis(uniform)["at_wind"]
    for a, b in zip(sheared_rows, uniform_rows, strict=True):
        length = a["tether_length_m"]
        ratio = (max(length * math.sin(EL_15), 1.0) / 10.0) ** 0.14
        assert a["wind_at_drone_mps"] == pytest.approx(7.0 * ratio, rel=1e-12)
        assert a["power_w"] == pytest.approx(b["power_w"] * ratio**3, rel=1e-9)
        assert a["glide_ratio"] == b["glide_ratio"]


def test_with_shear_the_longest_tether_is_found_past_the_bounds_rise():
    """With shear the bound first rises with the length (more wind aloft), then falls (more
    tether drag): the longest tether that reaches a power lies on the falling side even when
    the airframe alone (L = 0, wind at 1 m) does not reach it."""
    params = load_params(overrides=SHEAR)
    C = Plant(params).constants

    def bound(length: float) -> float:
        wind = wind_at_drone(params, 7.0, EL_15, length)
        return traction_limit(params, wind, EL_15, length, constants=C).power_w

    assert bound(0.0) < 908.6 < bound(100.0)
    longest = longest_tether_for(params, 908.6, 7.0, EL_15, constants=C)
    assert 100.0 < longest < params.tether.max_length
    assert bound(longest) >= 908.6 > bound(longest + 0.02)
    assert all(bound(L) < 908.6 for L in np.arange(longest + 1.0, params.tether.max_length, 5.0))
