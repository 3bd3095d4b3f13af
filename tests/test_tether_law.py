"""The smooth slack law (paper eq. stiffness2)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from sim.tether import tether_tension

F_MAX, EPS_MAX, EPS0 = 1600.0, 0.01, 1e-4


def force(eps: float) -> float:
    return tether_tension(eps, 0.0, F_MAX, EPS_MAX, EPS0, 0.0)


def test_continuous_with_continuous_derivative_at_eps0():
    k = F_MAX / EPS_MAX
    h = 1e-10
    below, above = force(EPS0 - h), force(EPS0 + h)
    assert abs(above - below - 2 * h * k) < 1e-8  # no jump beyond the slope across eps_0
    slope_below = (force(EPS0) - force(EPS0 - 1e-9)) / 1e-9
    slope_above = (force(EPS0 + 1e-9) - force(EPS0)) / 1e-9
    assert abs(slope_below - k) / k < 1e-3
    assert abs(slope_above - k) / k < 1e-3


@given(st.floats(min_value=EPS0, max_value=0.05))
def test_equals_linear_law_above_eps0(eps):
    assert math.isclose(force(eps), F_MAX / EPS_MAX * eps, rel_tol=1e-12)


@given(st.floats(min_value=-1.0, max_value=EPS0))
def test_exponential_below_eps0_is_positive_and_below_the_taut_value(eps):
    f = force(eps)
    assert 0.0 <= f <= F_MAX / EPS_MAX * EPS0 + 1e-12
    assert math.isclose(
        f, F_MAX * EPS0 / (EPS_MAX * math.e) * math.exp(eps / EPS0), rel_tol=1e-9, abs_tol=1e-300
    )


def test_slack_tether_carries_nothing_and_breaking_force_at_max_elongation():
    assert force(-0.01) < 1e-30
    assert math.isclose(force(EPS_MAX), F_MAX)


def test_damping_never_makes_the_tether_push():
    eps = np.linspace(-0.01, 0.01, 101)
    for rate in (-10.0, 10.0):
        assert all(tether_tension(e, rate, F_MAX, EPS_MAX, EPS0, 0.05) >= 0.0 for e in eps)
