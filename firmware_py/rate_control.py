"""Low-level body-rate loop (the paper's "rotations" pole, 40 rad/s), with the full inertia.

Design model: I w' + w x (I w) = M. The law M = I k (w_ref - w) + w x (I w) cancels the gyroscopic
coupling (the inertia is not diagonal: I_zx couples roll and yaw) and leaves w' = k (w_ref - w) on
every axis, i.e. a closed-loop pole at -k.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from awe_core.scalar import clip

Array = NDArray[np.float64]


class RateController:
    def __init__(self, inertia: ArrayLike, gain: float, max_rate: float) -> None:
        self.inertia = np.asarray(inertia, dtype=float)
        self._inertia = self.inertia.tolist()
        self.gain = gain
        self.max_rate = max_rate

    def limit(self, rate_ref: ArrayLike) -> Array:
        """The reference clipped to the largest body rate [rad/s]."""
        return np.array(self._limited(_floats(rate_ref)))

    def update(self, rate_ref: ArrayLike, rates: ArrayLike) -> Array:
        """Body moment [N m] for a (limited) body-rate reference and measurement [rad/s]."""
        return self._moment(_floats(rate_ref), _floats(rates))

    def limited_update(self, rate_ref: ArrayLike, rates: ArrayLike) -> tuple[Array, Array]:
        """:meth:`limit`, then :meth:`update` on the limited reference: (limited reference
        [rad/s], body moment [N m]), with one conversion of each vector (every step)."""
        limited = self._limited(_floats(rate_ref))
        return np.array(limited), self._moment(limited, _floats(rates))

    def _limited(self, rate_ref: list[float]) -> list[float]:
        m = self.max_rate
        p, q, r = rate_ref
        return [clip(p, -m, m), clip(q, -m, m), clip(r, -m, m)]

    def _moment(self, rate_ref: list[float], rates: list[float]) -> Array:
        p, q, r = rates
        pr, qr, rr = rate_ref
        k = self.gain
        ex, ey, ez = k * (pr - p), k * (qr - q), k * (rr - r)
        (a, b, c), (d, e, f), (g, h, i) = self._inertia
        # I k (w_ref - w) + w x (I w), written out (this runs every step)
        hx, hy, hz = a * p + b * q + c * r, d * p + e * q + f * r, g * p + h * q + i * r
        return np.array(
            [
                a * ex + b * ey + c * ez + q * hz - r * hy,
                d * ex + e * ey + f * ez + r * hx - p * hz,
                g * ex + h * ey + i * ez + p * hy - q * hx,
            ]
        )


def _floats(v: ArrayLike) -> list[float]:
    """A 3-vector as plain floats (an array's own tolist when it is one: cheapest)."""
    return v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]
