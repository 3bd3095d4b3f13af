"""The heading reference's rate feed-forward (firmware_py/reference_rate.py): a limited, low-passed
difference. Oracles: a ramp's slope, the first-order step response, and the noise of a
quantised ramp as the HIL link makes it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_py.reference_rate import ReferenceRate

DT = 0.004  # the flight software's step
TAU = 1.0 / 40.0  # the rate pole's time constant
MAX_RATE = 2.0


def _rates(angles, tau=TAU, max_rate=MAX_RATE):
    f = ReferenceRate(DT, tau, max_rate)
    return np.array([f.update(float(a)) for a in angles])


def test_a_ramp_gives_its_slope_after_the_filter_settles():
    slope = 0.7  # rad/s
    t = np.arange(0, 1.0, DT)
    out = _rates(slope * t)
    assert out[0] == 0.0  # nothing to difference on the first step
    # backward-Euler first order: after n steps the error is slope (1 - alpha)^(n-1)
    alpha = DT / (DT + TAU)
    n = 20
    assert math.isclose(out[n], slope * (1.0 - (1.0 - alpha) ** n), rel_tol=1e-9)
    assert math.isclose(out[-1], slope, rel_tol=1e-9)


def test_no_spike_across_plus_minus_pi():
    t = np.arange(0, 1.5, DT)
    wrapped = np.angle(np.exp(1j * (2.0 + 1.5 * t)))  # crosses +pi at t = 0.76 s, settled
    assert np.ptp(wrapped) > 6.0
    out = _rates(wrapped)
    assert np.all(np.abs(out[150:] - 1.5) < 1e-6)


def test_a_jump_passes_at_most_max_rate_for_one_step():
    angles = np.r_[np.zeros(10), np.full(40, 0.8)]  # a target switch: 0.8 rad at once
    out = _rates(angles)
    alpha = DT / (DT + TAU)
    assert math.isclose(out.max(), alpha * MAX_RATE, rel_tol=1e-12)  # unfiltered: 200 rad/s
    assert out[-1] < 0.01 * alpha * MAX_RATE  # and it decays


def test_quantised_ramp_noise_is_suppressed():
    """A heading from velocities quantised to 1 cm/s at 25 m/s: 4e-4 rad steps of noise."""
    rng = np.random.default_rng(1)
    t = np.arange(0, 4.0, DT)
    slope = 0.3
    angles = slope * t + 0.01 / 25.0 * rng.uniform(-0.5, 0.5, t.size)
    raw = np.diff(angles) / DT
    out = _rates(angles)[250:]
    assert abs(out.mean() - slope) < 0.01
    # white quantisation noise differenced and low-passed: std times about sqrt(2 alpha^2/(2 - alpha))
    assert out.std() < 0.25 * np.std(raw)
    assert np.median(np.abs(np.diff(out))) < 0.1 * np.median(np.abs(np.diff(raw)))


def test_reset_forgets_the_last_angle_and_rate():
    f = ReferenceRate(DT, TAU, MAX_RATE)
    for a in (0.0, 0.004, 0.008):
        f.update(a)
    assert f.rate > 0.0
    f.reset()
    assert f.rate == 0.0 and f.update(2.0) == 0.0


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="dt > 0"):
        ReferenceRate(0.0, TAU, MAX_RATE)
