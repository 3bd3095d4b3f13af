"""How long a hover approach has made no progress (pure: times and distances come in).

In HOVER_TO_START the supervisor waits for the drone to reach the generation start point. When the
wind aloft is stronger than the hover holds (wind shear: 11 m/s at the mast is about 16 m/s at the
start point's height with exponent 0.14) the drone hovers on the spot, short of the point, and the
mission would wait for ever. The watch tells the supervisor how long the distance has not shrunk.
"""

from __future__ import annotations

import math


class ApproachWatch:
    """Time without progress [s]: since the distance to the target last fell ``step`` [m] below
    its best so far, or was within ``step`` of it (at the target, waiting is the gates' business,
    not a stall). The step comes with each distance, so a changed `supervisor.start_radius`
    applies at once."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """A new approach begins."""
        self._best = math.inf
        self._since: float | None = None

    def update(self, t: float, distance: float, step: float) -> float:
        """Add the distance [m] at time ``t`` [s]; return the time without progress [s] by
        ``step`` [m]."""
        if not step > 0.0:
            raise ValueError(f"approach step must be > 0 m, got {step}")
        if self._since is None or distance <= step or distance <= self._best - step:
            self._best = min(distance, self._best)
            self._since = t
        return t - self._since
