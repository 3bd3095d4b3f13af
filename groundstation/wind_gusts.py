"""The ground station's gust estimate: mean + 2 standard deviations of its wind over a sliding
window, from the samples the supervisor sees (pure: times come in with the samples).

The cut-in/cut-out window judges the wind as it is now; in turbulence the drone meets the gusts
around that mean, and a landing in gusts above what the hover holds (about 15 m/s here,
docs/workbench.md) drifts off the pad. So the supervisor also bounds this estimate
(`supervisor.cut_out_gust`).
"""

from __future__ import annotations

import math
from collections import deque

#: standard deviations above the mean that count as the gusts met (a normal wind exceeds it 2.3 %
#: of the time)
GUST_SIGMAS = 2.0


class GustEstimator:
    """Running mean and standard deviation of a scalar over a sliding window of seconds.

    The window comes with each sample, so a ground tool's change of `supervisor.gust_window`
    applies from the next sample on, whoever holds the estimator."""

    def __init__(self) -> None:
        self._samples: deque[tuple[float, float]] = deque()
        # sums of the deviations from the first sample, which keep the variance exact in steady
        # wind (a sum of squares of the speeds themselves would lose it to rounding)
        self._origin: float | None = None
        self._sum = 0.0
        self._sum_sq = 0.0

    def update(self, t: float, wind_speed: float, window: float) -> float:
        """Add the sample at time ``t`` [s] and return the gust estimate [m/s] over the ``window``
        [s] ending there: mean + GUST_SIGMAS standard deviations (population)."""
        if not window > 0.0:
            raise ValueError(f"gust window must be > 0 s, got {window}")
        if self._origin is None:
            self._origin = wind_speed
        d = wind_speed - self._origin
        self._samples.append((t, d))
        self._sum += d
        self._sum_sq += d * d
        while self._samples[0][0] < t - window:
            _, old = self._samples.popleft()
            self._sum -= old
            self._sum_sq -= old * old
        n = len(self._samples)
        mean = self._sum / n
        variance = max(self._sum_sq / n - mean * mean, 0.0)
        return self._origin + mean + GUST_SIGMAS * math.sqrt(variance)
