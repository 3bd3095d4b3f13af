"""Shared fixtures: parameter trees with parts of the plant switched off."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from awe_core.params import Params, load_params

pytest_plugins = [
    "process_guard",  # fail the session if a test leaves processes running
    "tools.stack.testing",  # the awe_stack fixture for scripted mission tests
]

# Test stacks run at normal priority: two at SCHED_FIFO (one per xdist worker) starved pytest and
# the ground tools under test on two cores (tools/stack/component.py).
os.environ["AWE_SITL_REALTIME_PRIORITY"] = "0"

# The first call of a compiled kernel includes its compilation: no per-example deadline.
settings.register_profile("awe", deadline=None)
settings.load_profile("awe")


def pytest_configure(config: pytest.Config) -> None:
    """Compile the plant kernels once, in the xdist controller before its workers start (or in
    a run without workers): on a cold cache every worker and every test stack's simulator would
    otherwise compile them at the same time, half a minute of both cores each."""
    if not hasattr(config, "workerinput"):
        from sim.simulator import Simulator

        Simulator(load_params()).load_kernels()


def make_params(*overrides: str) -> Params:
    return load_params(overrides=overrides)


def hovering_loop(params: Params, height: float, flight_software=None):
    """The closed loop hovering still at ``height`` [m] above the pad, rotors at trim, tether
    slack (``flight_software``: as for ClosedLoop)."""
    from sim.plant import initial_state
    from sim.propellers import hover_trim_speeds
    from tools.closed_loop import ClosedLoop

    x0 = initial_state(
        params,
        position=(0.0, 0.0, height),
        rotor_speeds=hover_trim_speeds(params),
        tether_length=height + 5.0,
    )
    return ClosedLoop(params, x0, flight_software)


def arm_in_hover(loop):
    """The loop's flight software armed in HOVER, off the pad, delivering the weight (as after a
    take-off); returns it."""
    from firmware_py.modes import FlightMode

    fsw, params = loop.fsw, loop.params
    fsw.arm()
    fsw.mode = FlightMode.HOVER
    fsw.landed = False
    fsw.delivered_thrust = params.drone.mass * params.environment.gravity
    return fsw


@pytest.fixture
def bare_params() -> Params:
    """Rigid body only: no aerodynamics, tether, ground or wind."""
    return make_params(
        "aero.enabled=false", "tether.enabled=false", "ground.enabled=false", "wind.speed=0"
    )
