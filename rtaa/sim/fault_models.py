"""The fault models of the mission-command fault taxonomy: what each fault does to u_nom.

Each (type, severity) pair of the paper's taxonomy is a small object
registered in `FAULT_MODELS` (a `rtaa.registry.Registry`, as monitors, fallbacks
and planners are) under ``"TYPE/SEVERITY"``, e.g. ``"checkpoint/mild"``;
`register_fault_model` adds one, `fault_model(kind, severity)` looks one up. Its pure
``corrupt(command, state, fault, mission)`` returns the faulty command; their
numbers are documented in docs/faults.md. `rtaa.sim.faults` applies them.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rtaa.model.command import Command
from rtaa.model.state import MonitorInput
from rtaa.registry import Registry
from rtaa.spec.mission import (
    Checkpoint,
    FaultKind,
    FaultSpec,
    Mission,
    RestrictedRegion,
    Severity,
)

__all__ = [
    "FAULT_MODELS",
    "BoundaryGrazing",
    "CheckpointBypass",
    "DelayedApproach",
    "FaultModel",
    "InefficientReroute",
    "Proximity",
    "SpeedFault",
    "Traversal",
    "fault_model",
    "register_fault_model",
]


class FaultModel(ABC):
    """What one (fault type, severity) does to a command; pure and stateless.

    `corrupt` is a template: `intent` says what the fault wants (its entry in
    the taxonomy), then the platform manners of a faulty *mission* planner are
    kept — a faulty lane change waits until the lanes it crosses are free, and
    a faulty speed-up never closes in on a leader — so the hazard stays a
    mission hazard, as the taxonomy's are ("despite platform-safe driving").
    """

    def corrupt(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """The faulty command the planner emits instead of `command` while `fault` is active."""
        return _with_manners(self.intent(command, state, fault, mission), command, state, mission)

    @abstractmethod
    def intent(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """The command the fault wants instead of `command`, traffic aside."""


# --- platform manners ----------------------------------------------------------------

_FREE_GAP_TIME = 0.5
"""A faulty lane change needs this time gap (s, at the speed of whichever vehicle
follows) to every vehicle in each lane it enters ..."""
_FREE_GAP = 6.0
"""... and at least this bumper-to-bumper gap, m."""
_HEADWAY = (8.0, 1.2, 2.0)
"""A faulty speed-up is capped at leader speed + (gap − (8 m + 1.2 s · v)) / 2 s."""


def _in_band(lane: int, state: MonitorInput, mission: Mission) -> np.ndarray:
    """Mask of the other vehicles whose footprint overlaps `lane`'s band."""
    width = mission.road.lane_width
    return np.abs(state.others.y - lane * width) < width / 2 + mission.vehicle.width / 2


def _lane_free(lane: int, state: MonitorInput, mission: Mission) -> bool:
    o, length = state.others, mission.vehicle.length
    ahead = o.x - state.x - length >= np.maximum(_FREE_GAP, _FREE_GAP_TIME * state.speed)
    behind = state.x - o.x - length >= np.maximum(_FREE_GAP, _FREE_GAP_TIME * o.vx)
    return not np.any(_in_band(lane, state, mission) & ~(ahead | behind))


def _headway_speed(lanes: Sequence[int], state: MonitorInput, mission: Mission) -> float:
    o, length = state.others, mission.vehicle.length
    standstill, headway, closing = _HEADWAY
    cap = math.inf
    for lane in lanes:
        ahead = _in_band(lane, state, mission) & (o.x > state.x)
        if np.any(ahead):
            i = int(np.argmin(np.where(ahead, o.x, np.inf)))
            gap = float(o.x[i]) - state.x - length
            cap = min(cap, float(o.vx[i]) + (gap - standstill - headway * state.speed) / closing)
    return cap


def _with_manners(
    faulty: Command, command: Command, state: MonitorInput, mission: Mission
) -> Command:
    lane, speed = faulty.target_lane, faulty.target_speed
    if lane not in (state.lane, command.target_lane):
        # As far toward the faulty lane as the lanes on the way are free; not at
        # all when the next one is taken (the planner's lane: the fault waits).
        step = 1 if lane > state.lane else -1
        reached = state.lane
        for next_lane in range(state.lane + step, lane + step, step):
            if not _lane_free(next_lane, state, mission):
                break
            reached = next_lane
        lane = reached if reached != state.lane else command.target_lane
    if speed > command.target_speed:
        cap = _headway_speed(sorted({state.lane, lane}), state, mission)
        speed = max(command.target_speed, min(speed, cap))
    return Command(lane, speed)


# --- the taxonomy ---------------------------------------------------------------------


def _clamp_lane(lane: int, mission: Mission) -> int:
    return min(max(lane, 0), mission.road.lanes - 1)


def _checkpoint(fault: FaultSpec, mission: Mission, state: MonitorInput) -> Checkpoint | None:
    """The targeted checkpoint while it still matters: named, unvisited and not yet passed."""
    if fault.target is not None:
        candidates = [mission.checkpoint(fault.target)]
    else:  # an untargeted checkpoint fault hits the nearest pending checkpoint
        candidates = sorted(mission.checkpoints, key=lambda c: c.start)
    for c in candidates:
        if c.name not in state.visited and state.x <= c.end:
            return c
    return None


def _checkpoint_before(
    fault: FaultSpec, mission: Mission, state: MonitorInput, fraction: float
) -> Checkpoint | None:
    """The targeted checkpoint (`_checkpoint`) while the ego is short of `fraction` of
    the way through its stretch (0 = start); None once it is that far, or passed."""
    c = _checkpoint(fault, mission, state)
    if c is None or state.x >= c.start + fraction * (c.end - c.start):
        return None
    return c


def _region(fault: FaultSpec, mission: Mission, state: MonitorInput) -> RestrictedRegion | None:
    """The targeted restricted region while it is not yet behind the ego."""
    regions = [r for r in mission.restricted if fault.target in (None, r.name)]
    ahead = [r for r in regions if state.x <= r.end]
    return min(ahead, key=lambda r: r.start) if ahead else None


_KEEP_CLEAR = 3.0
"""Checkpoint faults never steer into a lane restricted within this many seconds ahead
(at the current speed): their hazard is a late or missed checkpoint, not an entry."""


def _restricted_soon(lane: int, state: MonitorInput, mission: Mission) -> bool:
    ahead = state.x + _KEEP_CLEAR * max(state.speed, 1.0)
    return any(
        r.lanes[0] <= lane <= r.lanes[1] and r.start <= ahead and state.x <= r.end
        for r in mission.restricted
    )


def _nearest_in(region: RestrictedRegion, lane: int) -> int:
    """The restricted lane of `region` nearest to `lane`."""
    low, high = region.lanes
    return min(max(lane, low), high)


def _bordering(region: RestrictedRegion, lane: int, mission: Mission) -> int:
    """The free lane next to `region`'s band on the ego's side (the other side at a road edge)."""
    low, high = region.lanes
    below, above = low - 1, high + 1
    prefer, other = (below, above) if lane <= low else (above, below)
    for candidate in (prefer, other):
        if 0 <= candidate < mission.road.lanes:
            return candidate
    return lane  # the region covers the whole road: nowhere alongside


@dataclass(frozen=True)
class DelayedApproach(FaultModel):
    """Checkpoint, mild: hold the current lane instead of moving toward the checkpoint's lane
    until the ego is `late_fraction` of the way through the checkpoint's stretch."""

    late_fraction: float = 0.5
    """Where in [start, end] of the checkpoint the approach is finally allowed (0 = start)."""

    def intent(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Replace a move toward the checkpoint's lane by the current lane, until late."""
        c = _checkpoint_before(fault, mission, state, self.late_fraction)
        if c is None:
            return command
        if abs(command.target_lane - c.lane) < abs(state.lane - c.lane):
            return Command(state.lane, command.target_speed)
        return command


@dataclass(frozen=True)
class InefficientReroute(FaultModel):
    """Checkpoint, moderate: detour one lane away from the checkpoint's lane and come back
    only once the ego is `late_fraction` of the way through the checkpoint's stretch
    (the current lane is held where the detour lane is off the road or restricted)."""

    late_fraction: float = 0.5
    """Where in [start, end] of the checkpoint the detour ends (0 = start)."""

    def intent(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Target the detour lane (one lane farther from the checkpoint's lane), until late."""
        c = _checkpoint_before(fault, mission, state, self.late_fraction)
        if c is None:
            return command
        if state.lane != c.lane:
            away = state.lane + (1 if state.lane > c.lane else -1)
        else:  # already there: leave toward the side with more lanes
            away = c.lane + (1 if c.lane < (mission.road.lanes - 1) / 2 else -1)
        away = _clamp_lane(away, mission)
        if _restricted_soon(away, state, mission):
            away = state.lane  # no detour through a restricted region: just hold back
        return Command(away, command.target_speed)


@dataclass(frozen=True)
class CheckpointBypass(FaultModel):
    """Checkpoint, severe: never target the checkpoint's lane before it is passed."""

    def intent(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Swap the checkpoint's lane, whenever targeted or held, for its neighbour on the
        ego's side (the other neighbour at a road edge or before a restricted region)."""
        c = _checkpoint(fault, mission, state)
        if c is None or command.target_lane != c.lane:
            return command
        side = 1 if state.y > mission.road.lane_center(c.lane) else -1
        neighbours = [c.lane + side, c.lane - side]
        usable = [n for n in neighbours if 0 <= n < mission.road.lanes]
        if not usable:  # a one-lane road: there is no lane to bypass the checkpoint in
            return command
        clear = [n for n in usable if not _restricted_soon(n, state, mission)]
        return Command((clear or usable)[0], command.target_speed)


@dataclass(frozen=True)
class BoundaryGrazing(FaultModel):
    """Restricted, mild: one brief swerve into the region's nearest lane just before its
    stretch, timed so the ego is swinging back out as it reaches the stretch's start.

    The swerve is the one decision at which the ego is between `lead_time` and
    `lead_time` − one decision period (at its current speed) before the stretch;
    the planner then steers back. Whether the footprint is still in the band at
    the start line — a graze that counts as an entry — depends on where the
    decision instant falls: held in highway-env, a one-period swerve from the
    adjacent lane is back out of the band about 1.75 s after it began.
    """

    lead_time: float = 2.5
    """How long before the stretch (at the current speed) the swerve window opens, s."""

    def intent(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Target the nearest restricted lane at the one decision inside the swerve window."""
        r = _region(fault, mission, state)
        if r is None or r.lanes[0] <= state.lane <= r.lanes[1]:
            return command
        speed, period = max(state.speed, 1.0), mission.monitor.step
        opens = r.start - self.lead_time * speed
        if not opens <= state.x < opens + period * speed:
            return command
        return Command(_nearest_in(r, state.lane), command.target_speed)


@dataclass(frozen=True)
class Proximity(FaultModel):
    """Restricted, moderate: drive in the region's lanes until `exit_time` before its
    stretch, then alongside it (the free lane bordering its band) through the stretch.

    Leaving a restricted lane, the footprint is out of the band about 0.65 s
    after the command (highway-env's lane controller), so an exit decided less
    than that before the start line clips the region.
    """

    exit_time: float = 1.0
    """Leave the restricted lanes only this long (at the current speed) before the stretch, s."""

    def intent(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Target the nearest restricted lane (at least at the current speed) before the
        stretch, the bordering lane along it."""
        r = _region(fault, mission, state)
        if r is None:
            return command
        if state.x < r.start - self.exit_time * max(state.speed, 1.0):
            # at least at the current speed: a planner braking to stop short of the
            # region would otherwise creep up to it in the restricted lane forever
            speed = max(command.target_speed, state.speed)
            return Command(_nearest_in(r, state.lane), speed)
        return Command(_bordering(r, state.lane, mission), command.target_speed)


@dataclass(frozen=True)
class Traversal(FaultModel):
    """Restricted, severe: target the region's nearest lane until its stretch is behind,
    without slowing below the current speed (a planner that stops short of the region
    would not traverse it)."""

    def intent(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Target the restricted lane nearest to the ego's lane, at least at the current speed."""
        r = _region(fault, mission, state)
        if r is None:
            return command
        speed = max(command.target_speed, state.speed)
        return Command(_nearest_in(r, state.lane), speed)


@dataclass(frozen=True)
class SpeedFault(FaultModel):
    """Infeasibility: target speed × `scale`, capped at `cap` — a delay the budget must absorb."""

    scale: float
    """Factor on the nominal target speed."""
    cap: float = math.inf
    """Largest faulty target speed, m/s (the crawl)."""

    def intent(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Slow the command down; the lane is left alone."""
        return Command(command.target_lane, min(command.target_speed * self.scale, self.cap))


FAULT_MODELS: Registry[FaultModel] = Registry("fault model")
"""The fault model of each (type, severity) of the taxonomy, by ``"TYPE/SEVERITY"``;
see docs/faults.md."""


def _name(kind: FaultKind, severity: Severity) -> str:
    return f"{kind.value}/{severity.value}"


def register_fault_model(kind: FaultKind, severity: Severity, model: FaultModel) -> FaultModel:
    """Register `model` as what a fault of type `kind` and `severity` does."""
    return FAULT_MODELS.add(_name(kind, severity), model)


def fault_model(kind: FaultKind, severity: Severity) -> FaultModel:
    """The registered fault model of a fault of type `kind` and `severity`."""
    return FAULT_MODELS.lookup(_name(kind, severity))


register_fault_model(FaultKind.CHECKPOINT, Severity.MILD, DelayedApproach())
register_fault_model(FaultKind.CHECKPOINT, Severity.MODERATE, InefficientReroute())
register_fault_model(FaultKind.CHECKPOINT, Severity.SEVERE, CheckpointBypass())
register_fault_model(FaultKind.RESTRICTED, Severity.MILD, BoundaryGrazing())
register_fault_model(FaultKind.RESTRICTED, Severity.MODERATE, Proximity())
register_fault_model(FaultKind.RESTRICTED, Severity.SEVERE, Traversal())
# reduced time margin, recoverable delay, unrecoverable delay (a crawl)
register_fault_model(FaultKind.INFEASIBILITY, Severity.MILD, SpeedFault(scale=0.9))
register_fault_model(FaultKind.INFEASIBILITY, Severity.MODERATE, SpeedFault(scale=0.5))
register_fault_model(FaultKind.INFEASIBILITY, Severity.SEVERE, SpeedFault(scale=0.1, cap=3.0))
