"""`Command`: what a planner emits, a fault corrupts and a monitor judges."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Command"]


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
