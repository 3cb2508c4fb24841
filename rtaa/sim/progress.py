"""Mission progress z_t, tracked at every simulation frame.

`ProgressTracker` turns each frame of the highway-env world into a `Sample`,
steps the mission automaton with it, integrates fuel with the mission's fuel
model, and judges whether the episode is over and why (`Cause`). It sees the
world through plain numbers, so the frame loop in `MissionEnv` stays the only
code that touches highway-env's vehicles.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from rtaa.model import platform
from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.formula import Sample
from rtaa.spec.frames import time_test
from rtaa.spec.mission import Mission

__all__ = ["Cause", "MissionStatus", "ProgressTracker", "cause_of_violation"]


class Cause(StrEnum):
    """Why an episode ended: success, a failure, or a truncation."""

    SUCCESS = "success"
    MISSED_CHECKPOINT = "missed checkpoint"
    DEADLINE = "deadline"
    RESTRICTED_ENTRY = "restricted entry"
    ORDER = "order"
    BUDGET = "budget"
    RULE_VIOLATION = "rule violation"
    COLLISION = "collision"
    OFF_ROAD = "off-road"
    ROAD_END = "road end"
    STEP_LIMIT = "step limit"

    @property
    def is_truncation(self) -> bool:
        """True for the causes that cut an episode short rather than decide it."""
        return self in (Cause.ROAD_END, Cause.STEP_LIMIT)


# Several violations can appear in one frame (skipping the awaited checkpoint of
# an `order` rejects both); the most specific one is reported.
_PRIORITY = (
    Cause.COLLISION,
    Cause.OFF_ROAD,
    Cause.RESTRICTED_ENTRY,
    Cause.DEADLINE,
    Cause.MISSED_CHECKPOINT,
    Cause.ORDER,
    Cause.BUDGET,
    Cause.RULE_VIOLATION,
)


def cause_of_violation(violation: str, mission: Mission, sample: Sample) -> Cause:
    """The `Cause` for one automaton component name (``"checkpoint A"``, ``"budget.time"``, …).

    A checkpoint rejected while its range still lay ahead was rejected by its
    deadline (`DEADLINE`); otherwise its range was passed (`MISSED_CHECKPOINT`).
    """
    kind, _, name = violation.partition(" ")
    if kind == "checkpoint":
        checkpoint = mission.checkpoint(name)
        late = checkpoint.deadline is not None and time_test(
            ">", checkpoint.deadline, mission.simulation.frequency).holds(sample)  # on frames
        if late and sample.position <= checkpoint.end:
            return Cause.DEADLINE
        return Cause.MISSED_CHECKPOINT
    if kind == "restricted":
        return Cause.RESTRICTED_ENTRY
    if kind == "order":
        return Cause.ORDER
    if kind.startswith("budget"):
        return Cause.BUDGET
    return Cause.RULE_VIOLATION


@dataclass(frozen=True)
class MissionStatus:
    """What `MissionEnv` reports in ``info``: the mission progress at a frame."""

    time: float
    """Mission time since the start, s."""
    fuel: float
    """Fuel used since the start, L."""
    visited: tuple[str, ...]
    """Checkpoints visited so far, in the mission's declaration order."""
    violations: tuple[str, ...]
    """Automaton components in a rejecting state (e.g. ``"checkpoint A"``)."""
    goal_reached: bool
    accepting: bool
    """True when every component of the mission automaton accepts."""
    progress: float
    """Fraction of the way from the start to the goal, in [0, 1]."""
    cause: Cause | None
    """Why the episode ended; None while it runs."""

    def to_info(self) -> dict[str, Any]:
        """A plain dict of the status (the cause as its string), fresh on every call."""
        return {
            "time": self.time,
            "fuel": self.fuel,
            "visited": self.visited,
            "violations": self.violations,
            "goal_reached": self.goal_reached,
            "accepting": self.accepting,
            "progress": self.progress,
            "cause": None if self.cause is None else self.cause.value,
            "success": self.cause is Cause.SUCCESS,
        }


class ProgressTracker:
    """Mission time, fuel and automaton state, advanced one frame at a time."""

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.automaton = MissionAutomaton.from_mission(mission)
        self.state = self.automaton.initial()
        self.time = 0.0
        self.fuel = 0.0
        self.sample: Sample | None = None
        self.cause: Cause | None = None
        self._frames = 0

    def reset(self) -> None:
        """Start a new trace: time 0, no fuel used, the automaton's initial state.

        The caller then `advance`s with the start's sample: the start itself may
        already end the mission (e.g. inside a restricted region).
        """
        self.state = self.automaton.initial()
        self.time, self.fuel, self.cause, self._frames = 0.0, 0.0, None, 0
        self.sample = None

    def burn(self, speed: float, acceleration: float, dt: float) -> None:
        """Integrate fuel over one frame of `dt` s at the frame's start speed and applied
        acceleration (left Riemann sum, as the shared vehicle model integrates it)."""
        self.fuel += self.mission.vehicle.fuel_rate(speed, acceleration) * dt
        # Counting frames keeps mission time exact (k/f), where summing dt drifts.
        self._frames += 1
        self.time = self._frames * dt

    def sample_at(
        self,
        ego: tuple[float, float, float, int],
        target_lane: int,
        others: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> Sample:
        """The `Sample` of the current frame from the ego's (x, y, speed, lane), the lane it
        is steering to, and the other vehicles' x, y and longitudinal speed arrays."""
        x, y, speed, lane = ego
        ox, oy, ov = others
        vehicle = self.mission.vehicle
        gap = platform.gap(x, y, ox, oy, vehicle.length, vehicle.width)
        ttc = platform.ttc(
            x, speed, lane, ox, oy, ov, vehicle.length, vehicle.width,
            self.mission.road.lane_width, target_lane=None if target_lane == lane else target_lane,
        )
        return Sample(
            time=self.time, position=x, lane=lane, y=y, speed=speed,
            gap=float(gap), ttc=float(ttc), fuel=self.fuel,
        )

    def advance(self, sample: Sample, *, crashed: bool, on_road: bool) -> Cause | None:
        """Step the automaton with this frame's `sample` and return why the episode ends
        here, if it does (None: it goes on)."""
        self._observe(sample)
        if self.cause is None:
            self.cause = self._judge(sample, crashed=crashed, on_road=on_road)
        return self.cause

    def truncate(self, cause: Cause) -> None:
        """End the episode for a reason outside the mission (e.g. the step limit)."""
        if self.cause is None:
            self.cause = cause

    def status(self) -> MissionStatus:
        """The mission progress now."""
        a, st = self.automaton, self.state
        visited = a.visited(st)
        start, goal = self.mission.start.position, self.mission.goal.start
        x = self.sample.position if self.sample is not None else start
        span = goal - start
        progress = 1.0 if span <= 0 else min(max((x - start) / span, 0.0), 1.0)
        return MissionStatus(
            time=self.time,
            fuel=self.fuel,
            visited=tuple(c.name for c in self.mission.checkpoints if c.name in visited),
            violations=tuple(a.violations(st)),
            goal_reached=a.goal_reached(st),
            accepting=a.is_accepting(st),
            progress=progress,
            cause=self.cause,
        )

    def _observe(self, sample: Sample) -> None:
        self.sample = sample
        self.state = self.automaton.step(self.state, sample)

    def _judge(self, sample: Sample, *, crashed: bool, on_road: bool) -> Cause | None:
        a, st = self.automaton, self.state
        found: set[Cause] = set()
        if crashed:
            found.add(Cause.COLLISION)
        if not on_road and sample.position < self.mission.road.length:
            found.add(Cause.OFF_ROAD)
        if a.is_rejecting(st):
            found.update(cause_of_violation(v, self.mission, sample) for v in a.violations(st))
        for cause in _PRIORITY:
            if cause in found:
                return cause
        if a.goal_reached(st) and a.is_accepting(st):
            return Cause.SUCCESS
        if sample.position >= self.mission.road.length:
            return Cause.ROAD_END
        return None
