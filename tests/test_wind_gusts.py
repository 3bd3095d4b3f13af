"""The gust estimate (groundstation/wind_gusts.py) against numpy's mean and standard deviation
of the samples inside the window."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.wind_gusts import GUST_SIGMAS, GustEstimator


def test_the_estimate_is_the_windows_mean_plus_two_standard_deviations():
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.01, 0.1, 3000))  # uneven sample times over ~165 s
    winds = 9.0 + 1.5 * rng.standard_normal(times.size)
    gusts = GustEstimator()
    for i, (t, w) in enumerate(zip(times, winds, strict=True)):
        estimate = gusts.update(float(t), float(w), 20.0)
        inside = winds[: i + 1][times[: i + 1] >= t - 20.0]
        assert estimate == pytest.approx(inside.mean() + GUST_SIGMAS * inside.std(), abs=1e-9)


def test_a_steady_wind_is_its_own_gust_exactly():
    gusts = GustEstimator()
    assert all(gusts.update(0.04 * k, 7.0, 60.0) == 7.0 for k in range(5000))


def test_old_samples_leave_the_window():
    gusts = GustEstimator()
    for k in range(250):  # 10 s of gusts
        gusts.update(0.04 * k, 12.0 if k % 2 else 8.0, 10.0)
    assert gusts.update(10.0, 10.0, 10.0) > 13.0
    last = [gusts.update(10.0 + 0.04 * k, 10.0, 10.0) for k in range(1, 300)]  # then 12 s steady
    assert last[-1] == pytest.approx(10.0, abs=1e-9)


def test_the_window_must_be_positive():
    with pytest.raises(ValueError, match="gust window"):
        GustEstimator().update(0.0, 7.0, 0.0)


def test_a_shorter_window_applies_from_the_next_sample():
    """A ground tool shortens the window from 60 s to 10 s: the next estimate is that of the
    last 10 s alone (numpy over the same samples)."""
    rng = np.random.default_rng(5)
    winds = 10.0 + rng.standard_normal(2000)
    times = 0.04 * np.arange(winds.size)
    gusts = GustEstimator()
    for t, w in zip(times[:-1], winds[:-1], strict=True):
        gusts.update(float(t), float(w), 60.0)
    estimate = gusts.update(float(times[-1]), float(winds[-1]), 10.0)
    inside = winds[times >= times[-1] - 10.0]
    assert estimate == pytest.approx(inside.mean() + GUST_SIGMAS * inside.std(), abs=1e-9)
