"""Tether-break detection from what the ground station sees: the winch's load cell and length,
and the drone's position (docs/supervisor.md, "Tether break").

Two cues, either one is a break:

* **slack**: in a phase where the tether must pull, a force below ``failsafe.tether_break_force``
  [N] for ``failsafe.tether_break_time`` [s] without interruption. A tether that still holds the
  drone never stays that slack that long in normal flight (the margin is measured in
  docs/reliability.md). Phases that begin with a slack tether (the transitions into traction,
  and every traction: its hand-over pull can be a snatch) are watched only once the tether has pulled in
  them for ``failsafe.tether_pull_time`` without interruption, so that the wait for the first
  pull is not taken for a break, nor is a snatch of a still slack tether a pull.
* **overstretch**, in every phase the caller watches (the supervisor leaves out the hover
  phases near the pad, where the low-force winch pays out behind the drone): the drone's centre
  of gravity farther from the ground station than an intact tether can reach,
  d > L (1 + tether.max_elongation) + |drone.tether_attachment|
  + OVERSTRETCH_MARGIN, for OVERSTRETCH_TIME. An intact tether stretched past max_elongation
  would pull more than its breaking force, so this is physics, not tuning; it catches breaks
  where the force cannot (before the first pull, in the reentries), and sooner.

Both need a fresh winch report: with a stale length (a lost winch controller) the overstretch cue
would fire, so the supervisor checks a lost winch controller first.

Pure: the caller passes the time, the phase, the force, the length and the distance; no clock,
no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Hashable

from awe_core.params import Params

#: Overstretch cue: allowance for position and timing errors beyond the reach of an intact
#: tether [m] (telemetry positions are good to ~1 cm, the winch report is of the same instant).
OVERSTRETCH_MARGIN = 2.0
#: Overstretch cue: it must hold this long [s], so that one bad sample is no break.
OVERSTRETCH_TIME = 0.25
#: Durations are compared to within this [s] (times are differences of microsecond stamps).
TIME_TOLERANCE = 1e-6


class TetherBreakDetector:
    """Latches ``broken`` (and the ``cue`` that found it) once either cue held long enough."""

    def __init__(self, params: Params, taut_force: float) -> None:
        """``taut_force`` [N]: the force at which a phase that starts slack counts as pulling."""
        failsafe = params.failsafe
        self.break_force = failsafe.tether_break_force  # N
        self.break_time = failsafe.tether_break_time  # s
        self.taut_force = taut_force
        self.pull_time = failsafe.tether_pull_time  # s
        self.max_elongation = params.tether.max_elongation
        #: CG to attachment point [m]: the CG may be this much farther than the attachment point
        self.lever = math.sqrt(sum(c * c for c in params.drone.tether_attachment))
        self.broken = False
        self.cue: str | None = None  # "slack" or "overstretch" once broken
        self._phase: Hashable | None = None
        self._pulled = False
        self._taut_since: float | None = None  # the pull that may make _pulled, since [s]
        self._low_since: float | None = None
        self._far_since: float | None = None

    def reach(self, tether_length: float) -> float:
        """Farthest the drone's CG can be from the ground station on an intact tether [m]."""
        return tether_length * (1.0 + self.max_elongation) + self.lever + OVERSTRETCH_MARGIN

    @property
    def low_since(self) -> float | None:
        """Time [s] since which the watched force has been below the break force (None: not)."""
        return self._low_since

    def update(
        self,
        t: float,
        phase: Hashable,
        watched: bool,
        starts_slack: bool,
        tether_force: float,
        tether_length: float = math.inf,
        distance: float = 0.0,
    ) -> bool:
        """One update at time ``t`` [s]; True once broken.

        ``tether_force`` [N] and ``tether_length`` [m]: the winch report; ``distance`` [m]: the
        drone's CG from the ground station. ``watched``: ``phase`` needs a taut tether (slack
        cue); ``starts_slack``: it begins slack, so it is watched only after the force has
        stayed at or above ``taut_force`` in it for ``pull_time``. A phase change restarts the
        slack cue's watch.
        """
        if self.broken:
            return True
        if distance > self.reach(tether_length):
            if self._far_since is None:
                self._far_since = t
            if t - self._far_since >= OVERSTRETCH_TIME - TIME_TOLERANCE:
                self.broken, self.cue = True, "overstretch"
                return True
        else:
            self._far_since = None
        return self._slack(t, phase, watched, starts_slack, tether_force)

    def _slack(
        self, t: float, phase: Hashable, watched: bool, starts_slack: bool, tether_force: float
    ) -> bool:
        if phase != self._phase:
            self._phase = phase
            self._pulled = not starts_slack
            self._taut_since = None
            self._low_since = None
        if tether_force < self.taut_force:
            self._taut_since = None
        elif not self._pulled:
            if self._taut_since is None:
                self._taut_since = t
            self._pulled = t - self._taut_since >= self.pull_time - TIME_TOLERANCE
        if not (watched and self._pulled) or tether_force >= self.break_force:
            self._low_since = None
            return False
        if self._low_since is None:
            self._low_since = t
        if t - self._low_since >= self.break_time - TIME_TOLERANCE:
            self.broken, self.cue = True, "slack"
        return self.broken
