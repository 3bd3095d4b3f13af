"""The body-rate loop's law against its matrix form (numpy's products as the oracle): the moment
is I k (w_ref - w) + w x (I w) on the reference clipped to the largest rate, and the one-pass
``limited_update`` the flight software calls gives exactly the limit and the update in turn."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from firmware_py.rate_control import RateController
from tests.conftest import make_params

PARAMS = make_params()
rate = st.floats(-8.0, 8.0, allow_nan=False)
vector = st.tuples(rate, rate, rate)


@given(vector, vector)
def test_the_moment_is_the_inertia_law_on_the_clipped_reference(rate_ref, rates):
    inertia = np.array(PARAMS.drone.inertia, dtype=float)
    loop = RateController(inertia, gain=40.0, max_rate=3.0)
    w_ref, w = np.array(rate_ref), np.array(rates)
    limited = np.clip(w_ref, -3.0, 3.0)
    expected = inertia @ (40.0 * (limited - w)) + np.cross(w, inertia @ w)
    got_ref, got_moment = loop.limited_update(w_ref, w)
    assert np.array_equal(got_ref, limited)
    assert np.allclose(got_moment, expected, rtol=1e-12, atol=1e-9)
    # the one pass is the two calls in turn, bit for bit
    assert got_moment.tolist() == loop.update(loop.limit(w_ref), w).tolist()
    assert got_ref.tolist() == loop.limit(list(rate_ref)).tolist()
