"""The MPC fallback's discrete choice: which lane to drive toward, and when.

A fallback step's command is (target lane, target speed). The lane is the
non-convex part of the problem — keeping out of a restricted region or
reaching a checkpoint's lane is a choice between lanes, not a small move — so
the fallback enumerates a few *lane plans* and optimises the speed profile of
each (`rtaa.fallback.speed_ocp`). This module says which plans to try, and
which lane the mission wants (`MissionLanes.desired`):

1. the lane of the next required checkpoint — the one `order` awaits, else the
   unvisited one whose window ends first — while its window is still ahead;
2. otherwise the goal's lanes (the nearest of them), or the current lane;
3. in either case, not a lane that a restricted region covers over the stretch
   the ego reaches within the look-ahead: the nearest lane outside it instead.

The plans (`candidates`): all the way to the desired lane when it is two or
more away (one lane per decision period, from now), one lane toward it now,
toward it one decision period later (slow first, so a gap can open), and
staying; when the desired lane is the current one, staying first and the two
neighbours as escapes (a stopped car ahead). A plan changes at most one lane
per decision period, the world's own limit (its clamp is taken from the lane
each period starts in, as the monitor's check takes it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtaa.model.command import executable_lane
from rtaa.spec.mission import Checkpoint, Mission

__all__ = ["LanePlan", "MissionLanes"]


@dataclass(frozen=True)
class LanePlan:
    """Drive in `start` until step `change_at`, then toward `target` (one lane away);
    with `further`, on toward that lane from step `further_at` (the next decision
    period), one more lane every `period` steps, as the world allows one lane per
    decision period."""

    start: int
    """The ego's lane when the plan begins."""
    target: int
    """The lane of the first change (or `start`)."""
    change_at: int
    """The fallback step (0-based) from which the command names `target`."""
    further: int | None = None
    """The lane further changes head for, beyond `target`; None: no further change."""
    further_at: int = 0
    """The step from which the command names the lane after `target`."""
    period: int = 1
    """Steps between further changes (a decision period's)."""

    def lane_at(self, step: int) -> int:
        """The commanded lane at fallback step `step`."""
        if self.further is not None and step >= self.further_at:
            remaining = self.further - self.target
            moved = min(1 + (step - self.further_at) // self.period, abs(remaining))
            return self.target + (moved if remaining > 0 else -moved)
        return self.target if step >= self.change_at else self.start

    @property
    def final(self) -> int:
        """The lane the plan ends in."""
        return self.further if self.further is not None else self.target

    @property
    def label(self) -> str:
        """"stay", "left now", "right later", "left 2 lanes", ... for traces and messages."""
        if self.target == self.start:
            return "stay"
        side = "left" if self.target < self.start else "right"
        if self.further is not None:
            return f"{side} {abs(self.further - self.start)} lanes"
        return f"{side} {'now' if self.change_at == 0 else 'later'}"


class MissionLanes:
    """The lane the mission wants at a state, and the lane plans worth optimising."""

    def __init__(self, mission: Mission, lookahead: float) -> None:
        self.mission = mission
        self.lookahead = lookahead
        """How far ahead restricted regions count, s (at the speed limit)."""

    def next_checkpoint(self, x: float, visited: frozenset[str]) -> Checkpoint | None:
        """The checkpoint to reach next: the first unvisited one of `order`, else the
        unvisited one whose window ends first; None when its window has passed or none
        is left."""
        m = self.mission
        awaited = [name for name in m.order if name not in visited]
        if awaited:
            first = m.checkpoint(awaited[0])
            return first if first.end >= x else None
        ahead = [c for c in m.checkpoints if c.name not in visited and c.end >= x]
        return min(ahead, key=_window_end) if ahead else None

    def desired(self, x: float, lane: int, visited: frozenset[str]) -> int:
        """The lane the mission wants the ego in (see the module docstring)."""
        m = self.mission
        checkpoint = self.next_checkpoint(x, visited)
        if checkpoint is not None:
            wanted = checkpoint.lane
        elif m.goal.lanes is not None:
            low, high = m.goal.lanes
            wanted = min(max(lane, low), high)
        else:
            wanted = lane
        return self._unrestricted(wanted, x)

    def restricted_lanes(self, x: float) -> set[int]:
        """Lanes a restricted region covers between x and the look-ahead reach."""
        reach = x + self.mission.road.speed_limit * self.lookahead
        covered: set[int] = set()
        for region in self.mission.restricted:
            if region.end >= x - self.mission.vehicle.length and region.start <= reach:
                covered.update(range(region.lanes[0], region.lanes[1] + 1))
        return covered

    def _unrestricted(self, wanted: int, x: float) -> int:
        covered = self.restricted_lanes(x)
        if wanted not in covered:
            return wanted
        free = [lane for lane in range(self.mission.road.lanes) if lane not in covered]
        return min(free, key=lambda lane: (abs(lane - wanted), lane)) if free else wanted

    def candidates(self, lane: int, desired: int, later: int | None) -> list[LanePlan]:
        """Lane plans from `lane`, best first; `later` is the step of a delayed change
        and of a second one, the next decision period (None: the plan is too short)."""
        lanes = self.mission.road.lanes
        toward = executable_lane(desired, lane, lanes)
        plans: list[LanePlan] = []
        beyond = min(max(desired, 0), lanes - 1)
        if beyond != toward and toward != lane and later is not None:
            plans.append(LanePlan(lane, toward, 0, beyond, later, later))
        if toward != lane:
            plans.append(LanePlan(lane, toward, 0))
            if later is not None:
                plans.append(LanePlan(lane, toward, later))
            plans.append(LanePlan(lane, lane, 0))
        else:
            plans.append(LanePlan(lane, lane, 0))
            for side in (lane - 1, lane + 1):
                if 0 <= side < lanes:
                    plans.append(LanePlan(lane, side, 0))
        return plans


def _window_end(checkpoint: Checkpoint) -> tuple[float, float]:
    deadline = checkpoint.deadline if checkpoint.deadline is not None else math.inf
    return (checkpoint.end, deadline)
