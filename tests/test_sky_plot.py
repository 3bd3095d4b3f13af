"""The sky view of a run (tools.sky_plot, the paper's "elevation in polar plot"): on a synthetic
log whose path is known by construction, each phase is drawn where the ground station sees it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.supervisor import Phase
from tools.sky_plot import reentry_figure, sky_coordinates, traction_window

GREEN, RED = "tab:green", "tab:red"


def synthetic_log() -> dict[str, np.ndarray]:
    """On the pad, a climb, a traction figure of eight, a complete rotation at 25 deg elevation
    (the rotation reentry), a second traction, then on the pad again."""
    pad = 20
    t8 = np.linspace(0.0, 2.0 * math.pi, 200)
    eight_az, eight_el = np.radians(30.0) * np.sin(t8), np.radians(22.5 + 7.5 * np.sin(2 * t8))
    ring_az = np.linspace(0.0, 2.0 * math.pi, 360, endpoint=False) - math.pi
    ring_el = np.full(ring_az.size, np.radians(25.0))
    climb_el = np.radians(np.linspace(89.0, 40.0, 50))
    segments = [  # (phase, azimuth, elevation, height)
        (Phase.IDLE, np.zeros(pad), np.full(pad, math.pi / 2), np.zeros(pad)),
        (Phase.TAKEOFF, np.zeros(50), climb_el, np.linspace(2.0, 100.0, 50)),
        (Phase.TRACTION, eight_az, eight_el, np.full(200, 80.0)),
        (Phase.REENTRY, ring_az, ring_el, np.full(360, 120.0)),
        (Phase.TRACTION, eight_az, eight_el, np.full(200, 80.0)),
        (Phase.LANDED, np.zeros(pad), np.full(pad, math.pi / 2), np.zeros(pad)),
    ]
    return {
        "phase": np.concatenate([np.full(len(a), float(p)) for p, a, _, _ in segments]),
        "azimuth": np.concatenate([a for _, a, _, _ in segments]),
        "elevation": np.concatenate([e for _, _, e, _ in segments]),
        "z": np.concatenate([z for *_, z in segments]),
    }


def drawn(ax, colour: str) -> list:
    return [line for line in ax.get_lines() if line.get_color() == colour]


def test_the_sky_coordinates_put_the_zenith_in_the_centre_and_the_horizon_on_the_rim():
    theta, r = sky_coordinates([0.0, 0.5, -1.0], [math.pi / 2, 0.0, math.radians(25.0)])
    assert theta.tolist() == [0.0, 0.5, -1.0]  # the azimuth is the polar angle
    assert r == pytest.approx([0.0, 90.0, 65.0], abs=1e-12)


def test_the_traction_window_is_the_papers():
    # DESIGN.md section 4: elevation between about 15 and 30 deg, azimuth within +-40 deg
    assert traction_window() == (15.0, 30.0, 40.0)


def test_each_phase_is_drawn_where_the_ground_station_sees_it():
    log = synthetic_log()
    fig = reentry_figure([("rotation", log)])
    (ax,) = fig.axes
    assert ax.name == "polar"
    assert ax.get_theta_direction() == -1  # positive azimuth on the right
    assert ax.get_theta_offset() == pytest.approx(math.pi / 2)  # downwind at the top

    ring = drawn(ax, RED)
    assert len(ring) == 1
    theta, r = ring[0].get_data()
    assert np.asarray(r) == pytest.approx(np.full(360, 65.0))
    assert np.ptp(theta) == pytest.approx(2.0 * math.pi * 359 / 360)  # a whole turn

    # the two tractions are two lines, not one joined across the reentry; only one is labelled
    eights = drawn(ax, GREEN)
    assert len(eights) == 2
    traction = log["phase"] == Phase.TRACTION
    expected_theta, expected_r = sky_coordinates(
        log["azimuth"][traction], log["elevation"][traction]
    )
    got_theta = np.concatenate([line.get_data()[0] for line in eights])
    got_r = np.concatenate([line.get_data()[1] for line in eights])
    assert got_theta == pytest.approx(expected_theta)
    assert got_r == pytest.approx(expected_r)
    assert [line.get_label() for line in eights].count("traction") == 1
    assert got_r.min() >= 60.0 and got_r.max() <= 75.0  # inside the window's elevations

    # the rest of the flight thin and grey, but not the pad (its elevation means nothing)
    grey = drawn(ax, "0.6")
    assert len(grey) == 1
    _, grey_r = grey[0].get_data()
    assert len(grey_r) == 50 and np.asarray(grey_r).min() == pytest.approx(1.0)

    # the paper's window: 15-30 deg elevation (r 60-75), +-40 deg azimuth
    (window,) = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    w_theta, w_r = (np.asarray(v) for v in window.get_data())
    assert set(np.round(w_r, 9)) == {60.0, 75.0}
    assert np.abs(w_theta).max() == pytest.approx(math.radians(40.0))

    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert labels[:2] == ["75°", "60°"] and labels[-1] == "0°"  # radius read as elevation


def test_one_panel_per_run():
    log = synthetic_log()
    fig = reentry_figure([("a", log), ("b", log), ("c", log)])
    assert [ax.name for ax in fig.axes] == ["polar"] * 3
    assert [ax.get_title() for ax in fig.axes] == ["a", "b", "c"]
