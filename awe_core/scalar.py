"""Plain-float helpers for the code that runs at every step of the flight software and the winch.

On Python floats ``min(max(x, lo), hi)`` costs ~190 ns (two calls of the builtins, which parse
their arguments as iterables) and a conditional expression ~20 ns; a clamp runs ~20 times a
flight-software step.
"""

from __future__ import annotations


def clip(x: float, lo: float, hi: float) -> float:
    """``x`` limited to [lo, hi] (lo <= hi); NaN stays NaN, as with min and max."""
    return lo if x < lo else hi if x > hi else x
