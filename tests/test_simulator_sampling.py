"""The simulator's advance leaves the measurement of the state it reaches (the plant kernel measures
the end state in the same call): the sample taken next must be the plant's own measurement there,
bit for bit, whatever the number of physics steps, with turbulence and a gust on."""

from __future__ import annotations

import numpy as np
import pytest

from links.hil import ActuatorControls
from sim.simulator import Simulator
from tests.conftest import make_params


@pytest.mark.parametrize("steps", [1, 4, 7])
def test_the_sample_after_an_advance_is_the_measurement_of_the_end_state(steps):
    params = make_params(
        "wind.turbulence_intensity=0.15", "faults.gust_amplitude=3", "faults.gust_start=0.02"
    )
    sim = Simulator(params)
    hover = np.full(4, 520.0)
    sim.apply_actuators(ActuatorControls.encode(0, hover, np.array([0.1, -0.2, 0.0]), True, params))
    for _ in range(12):
        sim.advance(sim.step_count + steps)
        meas, diag = sim.plant.measure(sim.x, sim.u, sim.t)
        sample = sim.hil_sample()  # from the advance's measurement: no kernel call of its own
        assert sim._meas.tolist() == meas.tolist()
        assert sim._diag.tolist() == diag.tolist()
        sim._measured_at = -1  # measured afresh, the sample must not change
        assert sim.hil_sample() == sample


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_an_advance_that_reaches_a_non_finite_state_raises(bad):
    """The kernel returns the sum of the end state for this check: a NaN or inf anywhere in the
    state propagates into it (here a rotor speed, which the equations carry on)."""
    params = make_params()
    sim = Simulator(params)
    sim.advance(sim.step_count + 4)  # a finite state advances
    sim.x = sim.x.copy()
    sim.x[14] = bad
    with pytest.raises(FloatingPointError, match="not finite"):
        sim.advance(sim.step_count + 4)
