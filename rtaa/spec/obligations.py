"""What the rest of a mission needs: `Progress` (where a vehicle is in its mission)
and `Obligation` (one need against what is available), the vocabulary of the
feasibility bound (`rtaa.spec.feasibility`) and of `rtaa check`'s verdict."""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtaa.spec.mission import Mission

__all__ = ["Obligation", "Progress", "impossible", "span"]

_INF = math.inf


@dataclass(frozen=True, slots=True)
class Progress:
    """Where a vehicle is in its mission: its state and what is left to do."""

    position: float
    """Longitudinal position of the vehicle's centre, m."""
    lane: int
    """Lane index (the lane whose centre is closest)."""
    speed: float
    """m/s."""
    time: float
    """Mission time elapsed since the start, s."""
    fuel: float
    """Fuel used since the start, L."""
    remaining: tuple[str, ...]
    """Checkpoints still to visit, in any order."""
    y: float | None = None
    """Lateral position of the vehicle's centre, m (lane i is centred at i × lane
    width); None: anywhere in `lane`, which makes the bound looser, never wrong."""

    @classmethod
    def at_start(cls, mission: Mission) -> Progress:
        """The mission's start state: time 0, no fuel used, every checkpoint to visit,
        on the centre line of the start lane (where the world places the vehicle)."""
        start = mission.start
        return cls(
            position=start.position,
            lane=start.lane,
            speed=start.speed,
            time=0.0,
            fuel=0.0,
            remaining=tuple(c.name for c in mission.checkpoints),
            y=mission.road.lane_center(start.lane),
        )


@dataclass(frozen=True, slots=True)
class Obligation:
    """One thing the rest of the mission needs, against what is available.

    `needed` is a lower bound, in absolute terms: the earliest mission time (s)
    or the least total fuel used (L). An obligation that cannot be met at all
    (a checkpoint already passed, an order already broken) has ``needed = inf``
    and says why in `reason`.
    """

    subject: str
    """"checkpoint NAME" (its deadline), "budget.time", "budget.fuel", "goal", "order",
    or "state" (a state that is not finite)."""
    needed: float
    available: float
    unit: str
    """"s" or "L"."""
    reason: str = ""
    """Why the obligation cannot be met at all; "" when `needed` is finite."""

    @property
    def margin(self) -> float:
        """available − needed; −inf when the obligation cannot be met at all."""
        return -_INF if self.needed == _INF else self.available - self.needed

    @property
    def message(self) -> str:
        """What a user reads: which obligation, needed against available."""
        if self.reason:
            return self.reason
        if self.unit == "L":
            return (
                f"goal needs ≥ {_floor(self.needed, 3):.3f} L of fuel, "
                f"budget is {self.available:.3f} L"
            )
        what = "deadline is" if self.subject.startswith("checkpoint") else "time budget is"
        name = self.subject if self.subject.startswith("checkpoint") else "goal"
        return f"{name} needs ≥ {_floor(self.needed, 1):.1f} s, {what} {self.available:g} s"


def _floor(value: float, decimals: int) -> float:
    # A lower bound printed rounded up would claim more than was shown; the tiny
    # slack keeps 34.2 from printing as 34.1 after binary rounding.
    scale = 10.0**decimals
    return math.floor(value * scale + 1e-9) / scale


def impossible(subject: str, reason: str) -> Obligation:
    """An obligation that cannot be met at all, and why."""
    return Obligation(subject, _INF, 0.0, "s", reason)


def span(start: float, end: float) -> str:
    """A range of positions as a user reads it: "200–260 m", "from 850 m"."""
    return f"{start:g}–{end:g} m" if end < _INF else f"from {start:g} m"
