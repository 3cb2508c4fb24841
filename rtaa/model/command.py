"""`Command`: what a planner emits, a fault corrupts and a monitor judges."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["LANE_STEP", "Command", "executable_lane"]

LANE_STEP = 1
"""Lanes the world moves per decision period at most (as highway-env's
`MDPVehicle` does): a command naming a lane further away is executed one lane
at a time. It keeps lateral speed within what the feasibility bound assumes
(docs/physics.md)."""


@dataclass(frozen=True, slots=True)
class Command:
    """A high-level driving command, held over one decision period.

    The ego's tracking law (highway-env's lane and speed controllers, mirrored
    in `rtaa.model`) turns it into steering and acceleration at every frame.
    """

    target_lane: int
    """Lane index to drive in (0 = leftmost)."""
    target_speed: float
    """Speed to track, m/s."""

    def is_finite(self) -> bool:
        """True when the target speed is a finite number (fail-safe checks use it)."""
        return math.isfinite(self.target_speed)


def executable_lane(target: int, current: int, lanes: int) -> int:
    """The lane the world drives toward this period for a command naming `target`.

    At most `LANE_STEP` lanes from `current`, and within 0 .. lanes − 1.
    """
    low, high = max(current - LANE_STEP, 0), min(current + LANE_STEP, lanes - 1)
    return min(max(target, low), high)
