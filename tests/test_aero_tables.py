"""Lumped aerodynamic coefficient tables: targets, symmetries, continuity, staleness and loading."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim.aero_tables import DEFAULT_TABLE_PATH, AeroTables, interpolate, load_aero_tables
from sim.aerodynamics import table_lookup
from tools.aero_tables import (
    BoxWingAeroModel,
    build_tables,
    coefficients,
    key_numbers,
    tables_to_json,
    write_tables,
)

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def tables() -> AeroTables:
    return load_aero_tables()


def _row(tables: AeroTables, alpha_deg: float) -> int:
    i = int(np.argmin(np.abs(tables.alpha - alpha_deg * DEG)))
    assert abs(tables.alpha[i] - alpha_deg * DEG) < 1e-9, "alpha not on the grid"
    return i


def _col(tables: AeroTables, beta_deg: float) -> int:
    j = int(np.argmin(np.abs(tables.beta - beta_deg * DEG)))
    assert abs(tables.beta[j] - beta_deg * DEG) < 1e-9, "beta not on the grid"
    return j


# --- the packaged table ------------------------------------------------------------------------


def test_packaged_table_loads(tables: AeroTables) -> None:
    assert load_aero_tables(None).cL.shape == tables.cL.shape
    assert load_aero_tables(DEFAULT_TABLE_PATH).cL.shape == tables.cL.shape
    assert tables.alpha.ndim == tables.beta.ndim == 1
    assert tables.alpha[0] == pytest.approx(-math.pi) and tables.alpha[-1] == pytest.approx(math.pi)
    assert tables.beta[0] == pytest.approx(-math.pi / 2)
    assert tables.beta[-1] == pytest.approx(math.pi / 2)
    assert tables.alpha_step == pytest.approx(2 * DEG)
    assert tables.beta_step == pytest.approx(2 * DEG)
    assert tables.reference_surface_m2 == pytest.approx(0.21)
    for arr in (tables.alpha, tables.beta, tables.cL, tables.cD, tables.cS):
        assert arr.dtype == np.float64 and arr.flags.c_contiguous and not arr.flags.writeable
    for arr in (tables.cL, tables.cD, tables.cS):
        assert arr.shape == (tables.alpha.size, tables.beta.size)
        assert np.all(np.isfinite(arr))


def test_json_is_not_stale() -> None:
    stored = json.loads(DEFAULT_TABLE_PATH.read_text(encoding="utf-8"))
    assert stored == build_tables(BoxWingAeroModel()), "run: python -m tools.aero_tables"


def test_json_format() -> None:
    stored = json.loads(DEFAULT_TABLE_PATH.read_text(encoding="utf-8"))
    assert set(stored) == {
        "description",
        "reference_surface_m2",
        "model",
        "alpha_deg",
        "beta_deg",
        "cL",
        "cD",
        "cS",
    }
    assert stored["reference_surface_m2"] == 0.21
    assert stored["model"] == dataclasses.asdict(BoxWingAeroModel())
    for key in ("cL", "cD", "cS"):
        for row in stored[key]:
            for v in row:
                assert v == float(f"{v:.6g}"), "not rounded to 6 significant digits"


# --- targets (DESIGN.md §4) -------------------------------------------------------------------


def test_lift_maximum_before_stall(tables: AeroTables) -> None:
    j0 = _col(tables, 0.0)
    sel = (tables.alpha >= 0.0) & (tables.alpha <= 30 * DEG)
    c_lift = tables.cL[sel, j0]
    i = int(np.argmax(c_lift))
    assert 1.8 <= c_lift[i] <= 2.3
    assert 12 * DEG - 1e-9 <= tables.alpha[sel][i] <= 15 * DEG + 1e-9
    # it is a stall: lift drops clearly after the maximum
    assert tables.cL[_row(tables, 20.0), j0] < 0.6 * c_lift[i]


def test_attached_lift_slope(tables: AeroTables) -> None:
    j0 = _col(tables, 0.0)
    slope = (tables.cL[_row(tables, 4.0), j0] - tables.cL[_row(tables, -4.0), j0]) / (8 * DEG)
    assert 8.0 < slope < 10.5  # two AR-6.5 wings lumped on one wing's area


def test_zero_lift_drag(tables: AeroTables) -> None:
    assert 0.05 <= tables.cD[_row(tables, 0.0), _col(tables, 0.0)] <= 0.08


def test_induced_drag_and_glide_ratio() -> None:
    m = BoxWingAeroModel()
    # box wing: lumped k = 1/(2 pi AR e) with AR 6.5, e 1.3
    assert m.main_induced_factor == pytest.approx(1.0 / (2 * math.pi * 6.5 * 1.3))
    c_lift, c_drag, _ = coefficients(m, 6 * DEG, 0.0)
    assert c_drag == pytest.approx(m.cd0_total + m.main_induced_factor * c_lift**2, rel=0.05)
    k = key_numbers(m)
    assert 10.0 < k["E_max"] < 20.0
    assert 1.8 <= k["cL_max"] <= 2.3 and 12.0 <= k["alpha_stall_deg"] <= 15.0
    assert 0.05 <= k["cD0"] <= 0.08
    assert k["cS_beta_per_rad"] < 0.0


def test_broadside_is_a_flat_plate(tables: AeroTables) -> None:
    j0 = _col(tables, 0.0)
    for alpha in (-90.0, 90.0):
        i = _row(tables, alpha)
        assert abs(tables.cL[i, j0]) < 0.05
        # both main wings as flat plates, c_N ~ 1.2 each on S, plus parasitic drag
        assert 2.2 <= tables.cD[i, j0] <= 2.7
    # same for a side wind on the lateral wings (hover, beta = +-90 deg)
    for beta in (-90.0, 90.0):
        assert 2.2 <= tables.cD[_row(tables, 0.0), _col(tables, beta)] <= 2.7


def test_pure_side_wind_force_does_not_depend_on_alpha(tables: AeroTables) -> None:
    """At beta = +-90 deg alpha is undefined: the force must be the same for every alpha."""
    for beta in (-90.0, 90.0):
        j = _col(tables, beta)
        np.testing.assert_allclose(tables.cL[:, j], 0.0, atol=1e-9)
        np.testing.assert_allclose(tables.cS[:, j], 0.0, atol=1e-9)
        np.testing.assert_allclose(tables.cD[:, j], tables.cD[0, j], atol=1e-9)


def test_drag_is_positive(tables: AeroTables) -> None:
    assert float(np.min(tables.cD)) > 0.0


def test_side_force_sign_and_growth(tables: AeroTables) -> None:
    for alpha in (-10.0, 0.0, 6.0, 12.0):
        i = _row(tables, alpha)
        betas = [b for b in range(0, 14, 2)]
        c_side = np.array([tables.cS[i, _col(tables, b)] for b in betas])
        assert c_side[0] == 0.0
        assert np.all(c_side[1:] < 0.0), "positive beta must give a restoring (negative) cS"
        assert np.all(np.diff(np.abs(c_side)) > 0.0), "|cS| must grow with |beta|"
    # restoring in the whole flight envelope, for every side-slip short of a pure side wind
    for alpha in range(-40, 42, 2):
        for beta in range(2, 90, 2):
            assert tables.cS[_row(tables, alpha), _col(tables, beta)] < 0.0
    # lateral stall at about 15-20 deg of beta
    i0 = _row(tables, 0.0)
    j = int(np.argmin(tables.cS[i0, tables.beta >= 0.0]))
    assert 14 * DEG <= tables.beta[tables.beta >= 0.0][j] <= 20 * DEG


def test_side_force_slope_from_lateral_wings() -> None:
    m = BoxWingAeroModel()
    _, _, cs = coefficients(m, 0.0, 1e-4)
    # doubled lateral area (2 S), low-aspect-ratio panel slope
    assert float(cs) / 1e-4 == pytest.approx(-m.lateral_lift_slope, rel=0.02)
    assert 3.0 < m.lateral_lift_slope < 2 * 2 * math.pi


def test_couplings(tables: AeroTables) -> None:
    """cL falls with |beta|; cS falls with |alpha|; lateral wings add drag in side-slip."""
    j0 = _col(tables, 0.0)
    for alpha in (4.0, 8.0, 12.0):
        i = _row(tables, alpha)
        c_lift = [tables.cL[i, _col(tables, b)] for b in (0, 10, 20, 30, 46)]
        assert np.all(np.diff(c_lift) < 0.0)
        assert tables.cD[i, _col(tables, 10.0)] > tables.cD[i, j0]
    j10 = _col(tables, 10.0)
    c_side = [abs(tables.cS[_row(tables, a), j10]) for a in (0, 20, 40)]
    assert np.all(np.diff(c_side) < 0.0)


def test_symmetries(tables: AeroTables) -> None:
    np.testing.assert_allclose(tables.cL, tables.cL[:, ::-1], atol=1e-9)
    np.testing.assert_allclose(tables.cD, tables.cD[:, ::-1], atol=1e-9)
    np.testing.assert_allclose(tables.cS, -tables.cS[:, ::-1], atol=1e-9)
    np.testing.assert_allclose(tables.cS[:, _col(tables, 0.0)], 0.0, atol=1e-9)


@given(
    st.floats(-math.pi, math.pi, allow_nan=False),
    st.floats(-math.pi / 2, math.pi / 2, allow_nan=False),
)
def test_model_symmetry_and_force_reconstruction(alpha: float, beta: float) -> None:
    m = BoxWingAeroModel()
    cl, cd, cs = coefficients(m, alpha, beta)
    cl2, cd2, cs2 = coefficients(m, alpha, -beta)
    assert cl2 == pytest.approx(cl, abs=1e-12)
    assert cd2 == pytest.approx(cd, abs=1e-12)
    assert cs2 == pytest.approx(-cs, abs=1e-12)
    # periodic in alpha
    cl3, cd3, cs3 = coefficients(m, alpha + 2 * math.pi, beta)
    assert (cl3, cd3, cs3) == pytest.approx((cl, cd, cs), abs=1e-9)
    # the resultant opposes the motion (the aerodynamic force does no positive work)
    assert cd > 0.0


def test_continuity(tables: AeroTables) -> None:
    """No jumps: neighbouring grid values (2 deg apart) differ by bounded amounts."""
    for name, bound in (("cL", 0.5), ("cD", 0.15), ("cS", 0.3)):
        arr = getattr(tables, name)
        assert float(np.max(np.abs(np.diff(arr, axis=0)))) < bound, name
        assert float(np.max(np.abs(np.diff(arr, axis=1)))) < bound, name
        np.testing.assert_array_equal(arr[0], arr[-1])  # periodic in alpha
        # smooth: second differences are small compared with the first ones near stall
        assert float(np.max(np.abs(np.diff(arr, n=2, axis=0)))) < bound, name


def test_coefficients_vectorised() -> None:
    m = BoxWingAeroModel()
    a = np.linspace(-math.pi, math.pi, 7)[:, None]
    b = np.linspace(-1.0, 1.0, 5)[None, :]
    out = coefficients(m, a, b)
    for arr in out:
        assert arr.shape == (7, 5) and arr.dtype == np.float64
    single = coefficients(m, float(a[2, 0]), float(b[0, 3]))
    for arr, s in zip(out, single, strict=True):
        assert arr[2, 3] == pytest.approx(float(s), abs=1e-15)


def test_model_validation() -> None:
    with pytest.raises(ValueError, match="main_aspect_ratio"):
        BoxWingAeroModel(main_aspect_ratio=0.0)
    with pytest.raises(ValueError, match="finite"):
        BoxWingAeroModel(cd0_body=math.nan)
    with pytest.raises(ValueError, match="step"):
        build_tables(alpha_step_deg=7.0)


# --- interpolation ------------------------------------------------------------------------------


def test_interpolate_nodes_and_bilinear(tables: AeroTables) -> None:
    aa, bb = np.meshgrid(tables.alpha, tables.beta, indexing="ij")
    cl, cd, cs = interpolate(tables, aa, bb)
    np.testing.assert_allclose(cl, tables.cL, atol=1e-12)
    np.testing.assert_allclose(cd, tables.cD, atol=1e-12)
    np.testing.assert_allclose(cs, tables.cS, atol=1e-12)
    i, j = _row(tables, 10.0), _col(tables, 4.0)
    mid = interpolate(tables, 11 * DEG, 5 * DEG)
    for got, arr in zip(mid, (tables.cL, tables.cD, tables.cS), strict=True):
        expected = 0.25 * (arr[i, j] + arr[i + 1, j] + arr[i, j + 1] + arr[i + 1, j + 1])
        assert np.ndim(got) == 0
        assert float(got) == pytest.approx(expected, abs=1e-12)


def test_interpolate_wraps_alpha_and_clamps_beta(tables: AeroTables) -> None:
    a = np.array([-3.0, -0.3, 0.2, 2.9, math.pi, -math.pi])
    b = np.array([0.1, -0.2, 0.3, -0.4, 0.0, 0.0])
    base = interpolate(tables, a, b)
    for shift in (2 * math.pi, -2 * math.pi, 4 * math.pi):
        for x, y in zip(base, interpolate(tables, a + shift, b), strict=True):
            np.testing.assert_allclose(x, y, atol=1e-9)
    # continuous across alpha = +-pi
    eps = 1e-7
    lo = interpolate(tables, math.pi - eps, 0.3)
    hi = interpolate(tables, -math.pi + eps, 0.3)
    for x, y in zip(lo, hi, strict=True):
        assert float(x) == pytest.approx(float(y), abs=1e-5)
    # beta beyond +-90 deg is clamped to the edge
    for x, y in zip(
        interpolate(tables, 0.5, 2.0), interpolate(tables, 0.5, math.pi / 2), strict=True
    ):
        assert float(x) == pytest.approx(float(y), abs=1e-12)


def test_interpolate_matches_model_in_attached_flow(tables: AeroTables) -> None:
    m = BoxWingAeroModel()
    rng = np.random.default_rng(1)
    a = rng.uniform(-8 * DEG, 10 * DEG, 200)
    b = rng.uniform(-10 * DEG, 10 * DEG, 200)
    for got, ref in zip(interpolate(tables, a, b), coefficients(m, a, b), strict=True):
        np.testing.assert_allclose(got, ref, atol=0.02)


# --- loader errors ------------------------------------------------------------------------------


def _write(path: Path, data: object) -> Path:
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


@pytest.fixture
def small_tables() -> dict:
    return build_tables(alpha_step_deg=30.0, beta_step_deg=30.0)


def test_custom_grid_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "t.json"
    written = write_tables(path, BoxWingAeroModel(), build_tables(None, 5.0, 10.0))
    assert json.loads(path.read_text(encoding="utf-8")) == written
    t = load_aero_tables(path)
    assert t.cL.shape == (73, 19)
    assert t.alpha_step == pytest.approx(5 * DEG) and t.beta_step == pytest.approx(10 * DEG)
    assert load_aero_tables(str(path)).cD.shape == (73, 19)
    assert tables_to_json(written) == path.read_text(encoding="utf-8")


def _assert_one_line_error(path: Path | str, match: str) -> None:
    with pytest.raises(ValueError, match=match) as info:
        load_aero_tables(path)
    assert "\n" not in str(info.value)


def test_loader_missing_file(tmp_path: Path) -> None:
    _assert_one_line_error(tmp_path / "nope.json", "cannot read")
    _assert_one_line_error(tmp_path, "cannot read")  # a directory


def test_loader_invalid_json(tmp_path: Path) -> None:
    p = tmp_path / "bad.json"
    p.write_text("{not json", encoding="utf-8")
    _assert_one_line_error(p, "invalid JSON")
    _assert_one_line_error(_write(tmp_path / "list.json", [1, 2]), "JSON object")


def test_loader_missing_key(tmp_path: Path, small_tables: dict) -> None:
    del small_tables["cS"]
    _assert_one_line_error(_write(tmp_path / "t.json", small_tables), "missing key.*cS")


def test_loader_bad_shape(tmp_path: Path, small_tables: dict) -> None:
    bad = dict(small_tables, cL=small_tables["cL"][:-1])
    _assert_one_line_error(_write(tmp_path / "a.json", bad), "cL has shape")
    bad = dict(small_tables, cD=[row[:-1] for row in small_tables["cD"]])
    _assert_one_line_error(_write(tmp_path / "b.json", bad), "cD has shape")
    ragged = [list(r) for r in small_tables["cS"]]
    ragged[3] = ragged[3][:-1]
    _assert_one_line_error(_write(tmp_path / "c.json", dict(small_tables, cS=ragged)), "cS must")
    bad = dict(small_tables, cL=[[1.0, "x"]])
    _assert_one_line_error(_write(tmp_path / "d.json", bad), "cL must")


def test_loader_non_uniform_or_short_grid(tmp_path: Path, small_tables: dict) -> None:
    alpha = list(small_tables["alpha_deg"])
    alpha[3] += 1.0
    bad = dict(small_tables, alpha_deg=alpha)
    _assert_one_line_error(_write(tmp_path / "a.json", bad), "alpha grid is not uniformly")
    beta = list(reversed(small_tables["beta_deg"]))
    _assert_one_line_error(_write(tmp_path / "b.json", dict(small_tables, beta_deg=beta)), "beta")
    short = [a * 0.5 for a in small_tables["alpha_deg"]]
    _assert_one_line_error(
        _write(tmp_path / "c.json", dict(small_tables, alpha_deg=short)), "from -180 to 180"
    )


def test_loader_non_finite(tmp_path: Path, small_tables: dict) -> None:
    c_drag = [list(r) for r in small_tables["cD"]]
    c_drag[2][1] = float("nan")
    p = tmp_path / "nan.json"
    p.write_text(json.dumps(dict(small_tables, cD=c_drag)), encoding="utf-8")  # writes NaN
    _assert_one_line_error(p, "cD contains non-finite")
    c_lift = [list(r) for r in small_tables["cL"]]
    c_lift[0][0] = None
    _assert_one_line_error(_write(tmp_path / "none.json", dict(small_tables, cL=c_lift)), "cL")


def test_loader_not_periodic_and_bad_surface(tmp_path: Path, small_tables: dict) -> None:
    c_lift = [list(r) for r in small_tables["cL"]]
    c_lift[-1][2] += 0.5
    _assert_one_line_error(
        _write(tmp_path / "p.json", dict(small_tables, cL=c_lift)), "alpha = -180 and \\+180"
    )
    for bad in (-1.0, "0.21", True):
        _assert_one_line_error(
            _write(tmp_path / "s.json", dict(small_tables, reference_surface_m2=bad)),
            "reference_surface_m2",
        )


def test_direct_construction_validates() -> None:
    good = load_aero_tables()
    with pytest.raises(ValueError, match="cS has shape"):
        AeroTables(good.alpha, good.beta, good.cL, good.cD, good.cS[:, :-1])
    t = AeroTables(
        list(good.alpha), list(good.beta), good.cL.tolist(), good.cD.tolist(), good.cS.tolist()
    )
    assert t.cL.dtype == np.float64 and t.cL.flags.c_contiguous


def test_a_nan_coordinate_gives_nan_without_indexing_outside_the_table():
    """A diverging plant reaches the lookup with NaN before the finite check ends the run;
    int(NaN) is undefined compiled (a wild read that crashed a test worker once) and an error
    interpreted. The lookup gives NaN; the same source interpreted shows it takes no int(NaN)."""
    table = np.arange(12.0).reshape(3, 4)
    for lookup in (table_lookup, table_lookup.py_func):
        for x, y in ((math.nan, 0.5), (0.5, math.nan), (math.nan, math.nan)):
            assert math.isnan(lookup(table, 0.0, 1.0, 0.0, 1.0, x, y))
        # finite coordinates, clamped at the edges, as before
        assert lookup(table, 0.0, 1.0, 0.0, 1.0, 0.5, 0.5) == pytest.approx(2.5)
        assert lookup(table, 0.0, 1.0, 0.0, 1.0, -5.0, 0.0) == 0.0
        assert lookup(table, 0.0, 1.0, 0.0, 1.0, 9.0, 9.0) == pytest.approx(11.0, abs=1e-7)
