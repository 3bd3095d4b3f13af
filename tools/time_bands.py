"""Stretches of a run log where a condition holds, and their shading on a time axis (the phase
bands of the figures)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from groundstation.supervisor import Phase

#: Band colours of the pumping phases: traction green, reentry red.
PHASE_BANDS = ((Phase.TRACTION, "#e3f5e1"), (Phase.REENTRY, "#fde4e1"))


def stretches(on: ArrayLike) -> list[tuple[int, int]]:
    """[start, end) index ranges where the boolean array ``on`` holds."""
    edges = np.flatnonzero(np.diff(np.r_[0, np.asarray(on).astype(int), 0]))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def shade(ax, t: np.ndarray, on: np.ndarray, colour: str) -> None:
    """Shade the time spans [s] where ``on`` holds."""
    for a, b in stretches(on):
        ax.axvspan(t[a], t[b - 1], color=colour, lw=0)


def shade_phases(ax, t: np.ndarray, phase: np.ndarray) -> None:
    """Background bands for the traction and reentry phases of a pumping mission."""
    for p, colour in PHASE_BANDS:
        shade(ax, t, phase == p, colour)
