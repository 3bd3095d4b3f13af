"""Tether-break detection from what the ground station sees: the winch's load cell
(docs/supervisor.md, "Tether break").

In a phase where the tether must pull, a force below ``failsafe.tether_break_force`` [N] for
``failsafe.tether_break_time`` [s] without interruption is a break: a tether that still holds the
drone never stays that slack that long in normal flight (the margin is measured in
docs/reliability.md). Phases that begin with a slack tether (the transitions into traction) are
watched only once the tether has pulled in them, so that the wait for the first pull is not taken
for a break.

Pure: the caller passes the time, the phase and the force; no clock, no I/O.
"""

from __future__ import annotations

from collections.abc import Hashable

from awe_core.params import Failsafe


class TetherBreakDetector:
    """Latches ``broken`` once the force stayed below the break force for the break time."""

    def __init__(self, failsafe: Failsafe, taut_force: float) -> None:
        """``taut_force`` [N]: the force at which a phase that starts slack counts as pulling."""
        self.break_force = failsafe.tether_break_force  # N
        self.break_time = failsafe.tether_break_time  # s
        self.taut_force = taut_force
        self.broken = False
        self._phase: Hashable | None = None
        self._pulled = False
        self._low_since: float | None = None

    @property
    def low_since(self) -> float | None:
        """Time [s] since which the watched force has been below the break force (None: not)."""
        return self._low_since

    def update(
        self, t: float, phase: Hashable, watched: bool, starts_slack: bool, tether_force: float
    ) -> bool:
        """One update at time ``t`` [s] with the measured ``tether_force`` [N]; True once broken.

        ``watched``: ``phase`` needs a taut tether; ``starts_slack``: it begins slack, so it is
        watched only after the force has reached ``taut_force`` in it. A phase change restarts
        the watch.
        """
        if self.broken:
            return True
        if phase != self._phase:
            self._phase = phase
            self._pulled = not starts_slack
            self._low_since = None
        if tether_force >= self.taut_force:
            self._pulled = True
        if not (watched and self._pulled) or tether_force >= self.break_force:
            self._low_since = None
            return False
        if self._low_since is None:
            self._low_since = t
        self.broken = t - self._low_since >= self.break_time
        return self.broken
