"""Mission-command fault injection: the taxonomy's fault models and the wrapper that applies them.

A fault F = (τ, a, d, s, h) of a schedule (`rtaa.spec.mission.FaultSpec`) corrupts
the planner's command u_nom, nothing else: the world, the observation and the
monitor are untouched. Each (type, severity) pair of the paper's taxonomy is a
small registered object, ``FAULT_MODELS[(kind, severity)]``, whose pure
``corrupt(command, state, fault, mission)`` returns the faulty command; their
numbers are documented in docs/faults.md.

`FaultInjector` is the gymnasium wrapper that decides, at each decision, which
faults of a schedule are active (activation formula on the current mission
sample, randomized onset, duration) and corrupts the command accordingly,
recording what it changed in ``info``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import gymnasium
import numpy as np

from rtaa.model.command import Command
from rtaa.monitor.admissible import current_sample
from rtaa.monitor.inputs import MonitorInput
from rtaa.spec.formula import Sample
from rtaa.spec.mission import (
    Checkpoint,
    FaultKind,
    FaultSchedule,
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
    "FaultClock",
    "FaultInjector",
    "FaultModel",
    "FaultStep",
    "InefficientReroute",
    "Proximity",
    "SpeedFault",
    "Traversal",
]


# --- the fault models ---------------------------------------------------------------


class FaultModel(ABC):
    """What one (fault type, severity) does to a command; pure and stateless."""

    @abstractmethod
    def corrupt(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """The faulty command the planner emits instead of `command` while `fault` is active."""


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


def _region(fault: FaultSpec, mission: Mission, state: MonitorInput) -> RestrictedRegion | None:
    """The targeted restricted region while it is not yet behind the ego."""
    regions = [r for r in mission.restricted if fault.target in (None, r.name)]
    ahead = [r for r in regions if state.x <= r.end]
    return min(ahead, key=lambda r: r.start) if ahead else None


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

    def corrupt(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Replace a move toward the checkpoint's lane by the current lane, until late."""
        c = _checkpoint(fault, mission, state)
        if c is None or state.x >= c.start + self.late_fraction * (c.end - c.start):
            return command
        if abs(command.target_lane - c.lane) < abs(state.lane - c.lane):
            return Command(state.lane, command.target_speed)
        return command


@dataclass(frozen=True)
class InefficientReroute(FaultModel):
    """Checkpoint, moderate: detour one lane away from the checkpoint's lane and come back
    only once the ego is `late_fraction` of the way through the checkpoint's stretch."""

    late_fraction: float = 0.25
    """Where in [start, end] of the checkpoint the detour ends (0 = start)."""

    def corrupt(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Target the detour lane (one lane farther from the checkpoint's lane), until late."""
        c = _checkpoint(fault, mission, state)
        if c is None or state.x >= c.start + self.late_fraction * (c.end - c.start):
            return command
        if state.lane != c.lane:
            away = state.lane + (1 if state.lane > c.lane else -1)
        else:  # already there: leave toward the side with more lanes
            away = c.lane + (1 if c.lane < (mission.road.lanes - 1) / 2 else -1)
        return Command(_clamp_lane(away, mission), command.target_speed)


@dataclass(frozen=True)
class CheckpointBypass(FaultModel):
    """Checkpoint, severe: never target the checkpoint's lane before it is passed."""

    def corrupt(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Swap the checkpoint's lane, whenever targeted or held, for its neighbour on the
        ego's side (the other neighbour at a road edge)."""
        c = _checkpoint(fault, mission, state)
        if c is None or command.target_lane != c.lane:
            return command
        side = 1 if state.y > mission.road.lane_center(c.lane) else -1
        lane = c.lane + side
        if not 0 <= lane < mission.road.lanes:
            lane = c.lane - side
        return Command(_clamp_lane(lane, mission), command.target_speed)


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

    def corrupt(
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

    def corrupt(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Target the nearest restricted lane before the stretch, the bordering lane along it."""
        r = _region(fault, mission, state)
        if r is None:
            return command
        if state.x < r.start - self.exit_time * max(state.speed, 1.0):
            return Command(_nearest_in(r, state.lane), command.target_speed)
        return Command(_bordering(r, state.lane, mission), command.target_speed)


@dataclass(frozen=True)
class Traversal(FaultModel):
    """Restricted, severe: target the region's nearest lane until its stretch is behind,
    without slowing below the current speed (a planner that stops short of the region
    would not traverse it)."""

    def corrupt(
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

    def corrupt(
        self, command: Command, state: MonitorInput, fault: FaultSpec, mission: Mission
    ) -> Command:
        """Slow the command down; the lane is left alone."""
        return Command(command.target_lane, min(command.target_speed * self.scale, self.cap))


FAULT_MODELS: dict[tuple[FaultKind, Severity], FaultModel] = {
    (FaultKind.CHECKPOINT, Severity.MILD): DelayedApproach(),
    (FaultKind.CHECKPOINT, Severity.MODERATE): InefficientReroute(),
    (FaultKind.CHECKPOINT, Severity.SEVERE): CheckpointBypass(),
    (FaultKind.RESTRICTED, Severity.MILD): BoundaryGrazing(),
    (FaultKind.RESTRICTED, Severity.MODERATE): Proximity(),
    (FaultKind.RESTRICTED, Severity.SEVERE): Traversal(),
    # reduced time margin, recoverable delay, unrecoverable delay (a crawl)
    (FaultKind.INFEASIBILITY, Severity.MILD): SpeedFault(scale=0.8),
    (FaultKind.INFEASIBILITY, Severity.MODERATE): SpeedFault(scale=0.5),
    (FaultKind.INFEASIBILITY, Severity.SEVERE): SpeedFault(scale=0.1, cap=3.0),
}
"""The fault model of each (type, severity) of the taxonomy; see docs/faults.md."""


# --- activation ------------------------------------------------------------------------


_TIME_SLACK = 1e-6
"""Decision times are k·Δ up to rounding; a fault of d s stays active for exactly the
decisions in [onset, onset + d)."""


class FaultClock:
    """When one fault is active in an episode: ``update(sample)`` at every decision.

    The fault triggers at the first decision whose sample satisfies its
    activation formula; it becomes active `delay` seconds later (at the first
    decision at or after that time) and stays active to the end (persistent)
    or for its duration, then stops for good.
    """

    def __init__(self, fault: FaultSpec, delay: float = 0.0) -> None:
        self.fault = fault
        self.delay = delay
        self.triggered: float | None = None
        """Mission time the activation formula first held, s."""
        self.onset: float | None = None
        """Mission time the fault became active, s."""

    def reset(self, delay: float = 0.0) -> None:
        """Forget the episode; the next one waits `delay` s after its trigger."""
        self.delay, self.triggered, self.onset = delay, None, None

    def update(self, sample: Sample) -> bool:
        """Whether the fault is active at the decision of `sample`."""
        t = sample.time
        if self.triggered is None:
            if not self.fault.activation.holds(sample):
                return False
            self.triggered = t
        if self.onset is None:
            if t < self.triggered + self.delay - _TIME_SLACK:
                return False
            self.onset = t
        duration = self.fault.duration
        return duration is None or t < self.onset + duration - _TIME_SLACK


# --- the wrapper -------------------------------------------------------------------


@dataclass(frozen=True)
class FaultStep:
    """What fault injection did at one decision (``info["fault"]``)."""

    active: tuple[str, ...]
    """Names of the faults active at this decision, in schedule order."""
    nominal: Command
    """The planner's command u_nom."""
    faulty: Command
    """The command passed on (u_nom itself when no fault is active or none changed it)."""

    @property
    def changed(self) -> bool:
        """True when the faults changed the command."""
        return self.faulty != self.nominal


class FaultInjector(gymnasium.ActionWrapper, gymnasium.utils.RecordConstructorArgs):
    """Corrupts the command of a `MissionEnv` by a fault schedule; changes nothing else.

    `schedule` names a schedule of the env's mission (or is one; None: inject
    nothing). With `activation_delay` = (low, high), each fault becomes active a
    delay drawn uniformly from [low, high] s after its formula first holds,
    from a generator seeded by the episode seed given to `reset`. The
    constructor arguments are recorded (``spec.additional_wrappers``), so a run
    can be replayed. Each step's ``info["fault"]`` is a `FaultStep`.
    """

    def __init__(
        self,
        env: gymnasium.Env[Any, Any],
        schedule: str | FaultSchedule | None,
        *,
        activation_delay: tuple[float, float] | None = None,
    ) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(
            self, schedule=schedule, activation_delay=activation_delay
        )
        gymnasium.ActionWrapper.__init__(self, env)
        mission: Mission = self.env.unwrapped.mission  # type: ignore[attr-defined]
        if isinstance(schedule, str):
            schedule = mission.schedule(schedule)
        self.mission = mission
        self.schedule = schedule
        if activation_delay is not None and not 0 <= activation_delay[0] <= activation_delay[1]:
            raise ValueError(f"activation_delay must be 0 ≤ low ≤ high, found {activation_delay}")
        self.activation_delay = activation_delay
        faults: Sequence[FaultSpec] = schedule.faults if schedule is not None else ()
        self.clocks = [FaultClock(f) for f in faults]
        self._rng = np.random.default_rng()
        self.last: FaultStep | None = None
        """What the last step did."""

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Reset the env and the faults; `seed` also seeds the activation delays."""
        if seed is not None:
            # A stream of its own: the env's generator, seeded alike, draws the traffic.
            self._rng = np.random.default_rng([seed, 0xFA])
        for clock in self.clocks:
            clock.reset(self._draw_delay())
        self.last = None
        return self.env.reset(seed=seed, options=options)

    def _draw_delay(self) -> float:
        if self.activation_delay is None:
            return 0.0
        low, high = self.activation_delay
        return float(self._rng.uniform(low, high))

    def action(self, action: Any) -> Command:
        """The faulty command for the planner's `action` at the current world state."""
        base = self.env.unwrapped
        nominal: Command = base.action_type.to_command(action)  # type: ignore[attr-defined]
        state = cast(MonitorInput, base.world_state())  # type: ignore[attr-defined]
        sample = current_sample(self.mission, state)
        active = [clock.fault for clock in self.clocks if clock.update(sample)]
        faulty = nominal
        for fault in active:
            model = FAULT_MODELS[(fault.kind, fault.severity)]
            faulty = model.corrupt(faulty, state, fault, self.mission)
        self.last = FaultStep(tuple(f.name for f in active), nominal, faulty)
        return faulty

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step with the faulty command; ``info["fault"]`` says what was changed."""
        obs, reward, terminated, truncated, info = super().step(action)
        info["fault"] = self.last
        return obs, reward, terminated, truncated, info
