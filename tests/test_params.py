"""The parameter tree: defaults, TOML, overrides and one-line errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from awe_core.params import ConfigError, Params, load_params, params_to_toml, with_field


def test_defaults_are_the_papers_tables():
    p = Params()
    assert p.drone.mass == 11.3
    assert p.drone.inertia[0][2] == -1.35
    assert p.propellers.max_speed == 12000
    assert p.tether.max_length == 500 and p.tether.initial_length == 5
    assert p.winch.radius == 0.159 and p.winch.inertia == 0.2 and p.winch.friction == 0.01
    assert p.wind.speed == 7.0


def test_toml_file_then_overrides(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[wind]\nspeed = 9\n[drone]\nmass = 12.5\n")
    p = load_params(cfg, ["wind.speed=10.5"])
    assert p.wind.speed == 10.5 and p.drone.mass == 12.5


def test_written_tree_loads_back_identical(tmp_path):
    p = load_params(
        overrides=["wind.speed=8", "aero.enabled=false", "drone.tether_attachment=[-1,0,0.1]"]
    )
    path = tmp_path / "params.toml"
    path.write_text(params_to_toml(p))
    assert load_params(path) == p


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("drone.mass=-1", "drone.mass: must be > 0"),
        ("drone.masss=1", "drone.masss: unknown parameter"),
        ("drone.mass=heavy", "drone.mass: expected a number"),
        ("wind.turbulence_seed=1.5", "wind.turbulence_seed: expected an integer"),
        ("aero.enabled=1", "aero.enabled: expected true or false"),
        ("drone.inertia=[[1,0,0],[0,1,0],[0,0,-1]]", "drone.inertia: must be positive definite"),
        ("drone.inertia=[[1,0,0],[0,1,0],[0.5,0,1]]", "drone.inertia: must be a symmetric"),
        ("drone.inertia=[1,2,3]", "drone.inertia: expected a 3x3 matrix"),
        ("tether.initial_length=600", "tether.initial_length: must be <="),
        ("tether.max_length=300", "supervisor.traction_end_length: must be <= tether.max_length"),
        (
            "supervisor.traction_end_length=501",
            "supervisor.traction_end_length: must be <= tether.max_length (500.0 m), got 501",
        ),
        ("nosuch.key=1", "nosuch: unknown parameter group"),
        ("mass=1", "expected group.name=value"),
    ],
)
def test_bad_values_raise_a_one_line_error_naming_the_key(override, message):
    with pytest.raises(ConfigError) as err:
        load_params(overrides=[override])
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_bad_toml_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[drone\nmass = 1\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_params(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_params(tmp_path / "missing.toml")
    unknown = tmp_path / "unknown.toml"
    unknown.write_text("[tether]\nlength = 3\n")
    with pytest.raises(ConfigError, match=r"tether\.length: unknown parameter"):
        load_params(unknown)


@pytest.mark.parametrize(
    "args",
    [
        ["params", "--set", "drone.mass=-3"],
        ["run", "--set", "tether.diameter=0", "--quiet"],
        ["steering", "--set", "steering.mass=x"],
    ],
)
def test_cli_reports_bad_input_in_one_line_with_status_2(args, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=None,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("awe-sitl: error: ")
    assert "Traceback" not in proc.stderr


def test_parameter_reference_in_docs_is_current():
    from pathlib import Path

    from awe_core.params import params_markdown

    doc = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"
    assert doc.read_text() == params_markdown(), "regenerate: awe-sitl params --markdown"


def test_a_ground_tools_change_is_checked_across_groups():
    """with_field (a PARAM_SET) sees the other groups: a traction past the drum is refused."""
    params = load_params()
    assert (
        with_field(params, "supervisor.traction_end_length", 500.0).supervisor.traction_end_length
        == 500.0
    )
    with pytest.raises(ConfigError, match=r"must be <= tether\.max_length"):
        with_field(params, "supervisor.traction_end_length", 501.0)
    with pytest.raises(ConfigError, match=r"must be <= tether\.max_length"):
        with_field(params, "tether.max_length", 359.0)
