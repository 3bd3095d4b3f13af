"""Flight modes of the flight software (append-only: values are logged and sent to ground tools)."""

from __future__ import annotations

from enum import IntEnum


class FlightMode(IntEnum):
    IDLE = 0  # disarmed or armed on the ground, rotors stopped
    HOVER = 1  # hover cascade to a position set-point (take-off, hold, move)
    LAND = 2  # hover cascade descending onto the pad
    TRANSITION_FORWARD = 3  # pitch over from hover into free flight
    FREE_FLIGHT = 4  # free flight: LQR attitude, altitude and waypoint navigation
    TRANSITION_BACK = 5  # pitch up from free flight into hover
    TETHERED = 6  # taut-tether crosswind flight towards switching target points
