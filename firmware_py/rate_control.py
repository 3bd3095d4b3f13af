"""Low-level body-rate loop (the paper's "rotations" pole, 40 rad/s), with the full inertia.

Design model: I w' + w x (I w) = M. The law M = I k (w_ref - w) + w x (I w) cancels the gyroscopic
coupling (the inertia is not diagonal: I_zx couples roll and yaw) and leaves w' = k (w_ref - w) on
every axis, i.e. a closed-loop pole at -k.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class RateController:
    def __init__(self, inertia: ArrayLike, gain: float, max_rate: float) -> None:
        self.inertia = np.asarray(inertia, dtype=float)
        self.gain = gain
        self.max_rate = max_rate

    def limit(self, rate_ref: ArrayLike) -> Array:
        """The reference clipped to the largest body rate [rad/s]."""
        return np.clip(np.asarray(rate_ref, dtype=float), -self.max_rate, self.max_rate)

    def update(self, rate_ref: ArrayLike, rates: ArrayLike) -> Array:
        """Body moment [N m] for a (limited) body-rate reference and measurement [rad/s]."""
        w = np.asarray(rates, dtype=float)
        return self.inertia @ (self.gain * (np.asarray(rate_ref) - w)) + np.cross(
            w, self.inertia @ w
        )
