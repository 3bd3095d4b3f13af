"""The plant's inputs in real time: the newest actuator controls and winch torque that arrived, but
never older than ``stack.realtime_max_command_age`` of simulated time while their sender is alive.

On a loaded machine a starved flight software (or winch controller) would let the plant fly on a
command computed long ago: a 0.2 s stall at ``--speed 3`` is 0.6 s of simulated time on frozen rotor
speeds, enough to tip the drone over. Instead the plant waits for a newer command (at most
LATE_WAIT_MAX of wall time) and simulated time slips behind the wall clock by the wait, as
Gazebo's real-time factor drops below 1 when PX4 lags in lockstep. The simulator logs each wait
of LOG_WAIT_MIN or longer as it ends, and on its way out the count and the wall time of all. A
latency injected on a link (``faults.hil_delay``, ``faults.zenoh_delay``; wall time, each way)
adds its round trip to that sender's budget: the injected lag is a test condition, not lateness.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from links.hil import ActuatorControls, actuators_from_message
from links.winch import DriveCommand
from tools.stack.errors import LinkTimeoutError
from tools.stack.liveliness import Liveliness, record_since
from tools.stack.mavlink_udp import MavlinkUdp
from tools.stack.zenoh_link import Inbox

#: Longest wall-clock wait for one late command [s]; then the plant runs on with what it has (a
#: dead component is the launcher's to handle, a lost winch controller the drive failsafe's).
LATE_WAIT_MAX = 1.0
#: Waits at least this long [s of wall time] are logged one by one as they end (the many shorter
#: ones of a busy machine only in the total at exit).
LOG_WAIT_MIN = 0.01
FLIGHT_SOFTWARE, WINCH_CONTROLLER = "flight software", "winch controller"  # the late senders


def checked_actuators(hil: MavlinkUdp, m) -> ActuatorControls | None:
    """The message's actuator commands, or None (counted as rejected) if they are not valid."""
    try:
        return actuators_from_message(m)
    except ValueError:
        hil.rejected += 1
        return None


def _newest_actuators(hil: MavlinkUdp, oldest_usec: int = -1) -> Callable:
    """An ``accept`` for MavlinkUdp: the newest valid actuator controls of a sample at
    ``oldest_usec`` or later among the messages, or None."""

    def newest(msgs: list) -> ActuatorControls | None:
        found = None
        for m in msgs:
            if m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.time_usec >= oldest_usec:
                found = checked_actuators(hil, m) or found
        return found

    return newest


class LatePeers:
    """Real time: takes the newest commands, waits for a late sender (see the module)."""

    def __init__(
        self,
        max_age: float,
        speed: float = 1.0,
        hil_delay: float = 0.0,
        zenoh_delay: float = 0.0,
        log: Callable[[str], None] | None = None,
    ) -> None:
        """``max_age``: oldest command the plant flies on [s of simulated time], 0: never wait;
        ``speed``: simulated over wall time; the links' injected latencies [wall s, each way];
        ``log``: told of each wait of LOG_WAIT_MIN or longer as it ends (a process killed later
        still leaves them)."""
        self.log = log
        self.waiting = max_age > 0
        self.budget_us = {  # per sender: max_age plus the injected round trip in simulated time
            FLIGHT_SOFTWARE: round((max_age + 2 * hil_delay * speed) * 1e6),
            WINCH_CONTROLLER: round((max_age + 2 * zenoh_delay * speed) * 1e6),
        }
        #: per sender, the time stamp of the sample (drive state) its command in force answers [us]
        self.newest_us = dict.fromkeys(self.budget_us, 0)
        self.waits = {who: [0, 0.0] for who in self.budget_us}  # count, wall s

    @property
    def slipped(self) -> float:
        """Wall time spent waiting [s]: how far simulated time is behind the wall clock's pace."""
        return sum(w[1] for w in self.waits.values())

    def _take(self, who: str, got, t_us: int, due: bool, wait: Callable):
        """``got`` (the newest arrived, or None), or at an instant of ``who`` (``due``) where it
        is late, what ``wait(oldest_us)`` brings within LATE_WAIT_MAX (None: silent)."""
        if got is not None:
            self.newest_us[who] = max(self.newest_us[who], got.time_usec)
        if not (due and self.waiting and t_us - self.newest_us[who] > self.budget_us[who]):
            return got
        since = time.monotonic()
        late = wait(t_us - self.budget_us[who])
        w = self.waits[who]
        waited = time.monotonic() - since
        w[0] += 1
        w[1] += waited
        if self.log is not None and waited >= LOG_WAIT_MIN:
            outcome = "gave up" if late is None else "got its command"
            self.log(
                f"real time: late {who} at t = {t_us * 1e-6:.3f} s: waited {waited:.3f} s of "
                f"wall time, {outcome}"
            )
        # silent for LATE_WAIT_MAX: run on, with a new budget from here
        self.newest_us[who] = t_us if late is None else late.time_usec
        return late or got

    def actuators(self, hil: MavlinkUdp, t_us: int, due: bool) -> ActuatorControls | None:
        """The newest actuator controls that arrived (None: none); at a flight-software instant
        (``due``) a late flight software is waited for."""

        def wait(oldest_us: int) -> ActuatorControls | None:
            try:
                return hil.wait_for(
                    _newest_actuators(hil, oldest_us), LATE_WAIT_MAX, "late actuators"
                )
            except LinkTimeoutError:
                return None

        got = _newest_actuators(hil)(hil.pending())
        return self._take(FLIGHT_SOFTWARE, got, t_us, due, wait)

    def torque(self, inbox: Inbox, t_us: int, due: bool, peer: Liveliness) -> DriveCommand | None:
        """The newest torque command that arrived (None: none); at a winch instant (``due``:
        the drive follows the controller) a late controller that is alive is waited for."""

        def wait(oldest_us: int) -> DriveCommand | None:
            return record_since(inbox, oldest_us, LATE_WAIT_MAX, peer)

        return self._take(WINCH_CONTROLLER, inbox.latest(), t_us, due and not peer.lost, wait)

    def report(self) -> str:
        parts = [f"{n} times for the {who} ({s:.3f} s)" for who, (n, s) in self.waits.items()]
        return (
            f"real time: waited {' and '.join(parts)} of wall time for late commands "
            "(simulated time slipped by it)"
        )
