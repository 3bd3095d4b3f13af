"""The paper's calibration targets on synthetic runs whose values are known by construction: which
rows count (settled traction only), the bands' edges, which strategy a target applies to, the
ranking across strategies, and the command's refusals. A flown run is checked in
tests/test_pumping_mission.py."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from groundstation.supervisor import Phase
from tests.conftest import make_params
from tools.calibration import (
    STATE_COLUMNS,
    TARGETS,
    calibration_result,
    check_run,
    format_summary,
    run_values,
)
from tools.cli import main

#: Rows per block of the synthetic log.
N = 50


def synthetic_log() -> dict[str, np.ndarray]:
    """Reentry, then a traction's first figure of eight (half figures 0 and 1), then its settled
    rows (half figures 2 and 3) with elevation 16..28 deg, azimuth -35..20 deg, tether force
    300..700 N (mean 500) and reel-out 2 m/s; the first figure and the reentry fly values far
    outside every band, which must not count."""
    settled = np.linspace(0.0, 1.0, 2 * N)
    phase = np.r_[np.full(N, int(Phase.REENTRY)), np.full(4 * N, int(Phase.TRACTION))]
    log = {
        "phase": phase,
        "half_figures": np.r_[np.zeros(N), np.repeat([0, 1, 2, 3], N)],
        "elevation": np.radians(np.r_[np.full(3 * N, 60.0), 16.0 + 12.0 * settled]),
        "azimuth": np.radians(np.r_[np.full(3 * N, 80.0), -35.0 + 55.0 * settled]),
        "tether_force": np.r_[np.full(3 * N, 1500.0), 300.0 + 400.0 * settled],
        "reel_speed": np.r_[np.full(3 * N, -4.0), np.full(2 * N, 2.0)],
    }
    for name in STATE_COLUMNS:
        log.setdefault(name, np.ones(5 * N))
    log["x_ref"] = np.full(5 * N, math.nan)  # a set-point column: NaN by design
    return log


SUMMARY = {
    "completed_cycles": 2,
    "touchdown_speed_mps": 0.3,
    "touchdown_distance_m": 0.1,
    "max_tether_force_n": 700.0,
    "cycle_efficiency": 0.6,
    "mean_traction_power_w": 900.0,
    "loyd_bound_w": 1000.0,
    "mean_cycle_power_w": 540.0,
}


def _checks(log=None, summary=None, *overrides):
    params = make_params(*overrides)
    checks = check_run(log or synthetic_log(), summary or SUMMARY, params)
    return {c.name: c for c in checks}


def test_only_the_settled_traction_rows_count():
    values = run_values(synthetic_log(), SUMMARY)
    assert values["elevation_min"] == pytest.approx(16.0)
    assert values["elevation_max"] == pytest.approx(28.0)
    assert values["azimuth_max"] == pytest.approx(35.0)  # |-35| beats 20
    assert values["force_mean"] == pytest.approx(500.0)
    assert values["force_variation"] == pytest.approx(400.0)
    assert values["reel_out_mean"] == pytest.approx(2.0)
    assert values["loyd_share"] == pytest.approx(0.9)
    assert values["non_finite_rows"] == 0.0


def test_a_run_inside_every_band_meets_every_target():
    checks = _checks()
    assert len(checks) == len(TARGETS)
    assert all(c.met for c in checks.values()), [c for c in checks.values() if not c.met]


@pytest.mark.parametrize(
    ("column", "rows", "value", "target"),
    [("elevation", slice(-3, None), np.radians(14.9), "elevation_min"),
     ("elevation", slice(-3, None), np.radians(30.1), "elevation_max"),
     ("azimuth", slice(-3, None), np.radians(-40.5), "azimuth_max"),
     ("tether_force", slice(3 * N, None), np.tile([198.0, 600.0], N), "force_mean"),
     ("reel_speed", slice(3 * N, None), 1.49, "reel_out_mean"),
     ("vx", slice(0, 1), math.nan, "non_finite_rows")],
)  # fmt: skip
def test_a_value_just_outside_its_band_misses_the_target(column, rows, value, target):
    log = synthetic_log()
    log[column] = log[column].copy()
    log[column][rows] = value
    checks = _checks(log)
    assert checks[target].met is False
    assert sum(not c.met for c in checks.values()) == 1


@pytest.mark.parametrize(
    ("key", "value", "target", "met"),
    [("cycle_efficiency", 0.0, "cycle_efficiency", False),  # must exceed 0
     ("cycle_efficiency", 1e-6, "cycle_efficiency", True),
     ("mean_cycle_power_w", 450.0, "cycle_power", True),
     ("mean_traction_power_w", 1100.5, "traction_power", False),
     ("loyd_bound_w", 1500.0, "loyd_share", True),  # 900 / 1500 = 0.6 exactly
     ("loyd_bound_w", 1501.0, "loyd_share", False),
     ("touchdown_speed_mps", 0.51, "touchdown_speed", False),
     ("completed_cycles", 1, "completed_cycles", False),
     ("mean_cycle_power_w", None, "cycle_power", False)],  # no cycle: not met
)  # fmt: skip
def test_the_band_edges(key, value, target, met):
    assert _checks(summary={**SUMMARY, key: value})[target].met is met


def test_a_force_variation_must_exceed_200_n():
    log = synthetic_log()
    log["tether_force"] = log["tether_force"].copy()
    log["tether_force"][3 * N :] = np.linspace(400.0, 600.0, 2 * N)  # exactly 200 N
    assert _checks(log)["force_variation"].met is False


def test_the_force_limit_is_the_parameter_trees():
    assert _checks(None, None, "winch_control.max_force=650")["max_tether_force"].met is False
    assert _checks(None, None, "winch_control.max_force=700")["max_tether_force"].met is True


def test_the_papers_traction_targets_apply_to_free_flight_only():
    checks = _checks(None, None, "supervisor.strategy=rotation")
    stated = {"elevation_min", "elevation_max", "azimuth_max", "force_mean", "force_variation",
              "reel_out_mean", "traction_power", "cycle_power"}  # fmt: skip
    assert {n for n, c in checks.items() if c.met is None} == stated
    assert all(c.met for n, c in checks.items() if n not in stated)


def _runs(efficiencies: dict[str, float], wind: float = 7.0):
    return [
        (s, synthetic_log(), {**SUMMARY, "cycle_efficiency": e, "completed": True},
         make_params(f"supervisor.strategy={s}", f"wind.speed={wind}"))
        for s, e in efficiencies.items()
    ]  # fmt: skip


def test_three_strategies_at_one_wind_are_ranked_as_the_paper_ranks_them():
    good = calibration_result(_runs({"free-flight": 0.8, "rotation": 0.4, "climb-descend": 0.2}))
    assert [(r["wind_speed_mps"], r["as_paper"]) for r in good["rankings"]] == [(7.0, True)]
    bad = calibration_result(_runs({"free-flight": 0.3, "rotation": 0.4, "climb-descend": 0.2}))
    assert bad["rankings"][0]["as_paper"] is False
    # two strategies, or two winds: nothing to rank
    mixed = _runs({"free-flight": 0.8, "rotation": 0.4}) + _runs({"climb-descend": 0.2}, 9.0)
    assert calibration_result(mixed)["rankings"] == []
    text = format_summary(good)
    assert "ranking at 7 m/s: as in the paper" in text and "ff 7" in text and "15/15" in text
    # two runs of one strategy at one wind: their columns say which folder each is
    twice = [("runs/a", *good_run[1:]) for good_run in _runs({"free-flight": 0.8})]
    twice += [("runs/b", *good_run[1:]) for good_run in _runs({"free-flight": 0.7})]
    head = format_summary(calibration_result(twice)).splitlines()[0]
    assert "ff 7 a" in head and "ff 7 b" in head


def _folder(tmp_path, name: str, summary: dict | None):
    folder = tmp_path / name
    folder.mkdir()
    if summary is not None:
        (folder / "summary.json").write_text(json.dumps(summary))
    return folder


@pytest.mark.parametrize(
    ("summary", "message"),
    [(None, "no run folder in it"),
     ({"job": "hover-demo"}, "a 'hover-demo' run, not a pumping mission's"),
     ({"job": "pumping"}, "no run log (log.parquet)")],
)  # fmt: skip
def test_a_folder_without_a_pumping_run_log_is_refused(tmp_path, capsys, summary, message):
    folder = _folder(tmp_path, "run", summary)
    assert main(["calibration", str(folder), "--out", str(tmp_path / "c")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_a_folder_whose_runs_all_lack_a_run_log_is_refused(tmp_path, capsys):
    parent = tmp_path / "sweep"
    parent.mkdir()
    _folder(parent, "r0000", {"job": "pumping"})
    _folder(parent, "r0001", {"job": "pumping"})
    assert main(["calibration", str(parent), "--out", str(tmp_path / "c")]) == 2
    assert "no run in it can be checked" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()


def test_a_missing_folder_is_refused(tmp_path, capsys):
    assert main(["calibration", str(tmp_path / "nowhere"), "--out", str(tmp_path / "c")]) == 2
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "file").write_text("")
    assert main(["calibration", str(tmp_path / "file"), "--out", str(tmp_path / "c")]) == 2
    assert "file: not a folder" in capsys.readouterr().err
