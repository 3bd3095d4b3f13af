"""The rate of an angle reference, for a rate feed-forward: its difference over one step, limited
and low-passed (a "dirty derivative").

The taut-tether heading reference comes from velocities that the HIL link quantises to 1 cm/s,
and from a side-slip lead that jumps when it saturates. Differenced over one 4 ms step, it was
1.7 rad/s RMS of noise: roll-rate references that jumped by 0.05 rad/s a step (median) and ran
the rotors into their 12000 rpm limit. A jump is not a rate, so each step passes at most
``max_rate`` of difference; the filter's time constant is the rate loop's 1/pole, faster than
anything the rate loop can follow (docs/control.md, "Taut-tether flight").
"""

from __future__ import annotations

from awe_core.scalar import clip
from firmware_py.attitude import wrap_angle


class ReferenceRate:
    def __init__(self, dt: float, time_constant: float, max_rate: float) -> None:
        """``dt`` [s] the step, ``time_constant`` [s] of the first-order low-pass, ``max_rate``
        [rad/s] the largest rate one step's difference may pass."""
        if dt <= 0.0 or time_constant < 0.0 or max_rate <= 0.0:
            raise ValueError(
                f"need dt > 0, time_constant >= 0, max_rate > 0; got {dt}, {time_constant},"
                f" {max_rate}"
            )
        self.dt = dt
        self.max_rate = max_rate
        self.alpha = dt / (dt + time_constant)  # backward-Euler first-order low-pass
        self.rate = 0.0  # [rad/s]
        self._last: float | None = None

    def reset(self) -> None:
        self.rate = 0.0
        self._last = None

    def update(self, angle: float) -> float:
        """The filtered rate [rad/s] of ``angle`` [rad] (wrapped: no jump at +-pi); 0 on the
        first step after a reset."""
        if self._last is not None:
            raw = wrap_angle(angle - self._last) / self.dt
            raw = clip(raw, -self.max_rate, self.max_rate)
            self.rate += self.alpha * (raw - self.rate)
        self._last = angle
        return self.rate
