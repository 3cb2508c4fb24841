"""One episode: world + planner + fault injection + optional monitor → trace records.

The pipeline of a decision is the paper's: the planner turns the world state
into u_nom; `FaultInjector` may corrupt it; `MonitorShield` runs it through the
assurance loop (`rtaa.assurance`: the monitor judges, on a rejection the
fallback plans and the monitor verifies the plan, or the emergency law brakes)
and executes what the loop chose — a command held for one decision period, or
a fallback's plan executed as planned. Both stages are gymnasium wrappers
around `MissionEnv`, each changing only the command, so an `Episode` only
plans and steps. Used by ``rtaa run`` and by the benches.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from rtaa.assurance import AssuranceLoop, AssuredStep
from rtaa.errors import ConfigError
from rtaa.fallback import FALLBACKS, Fallback, make_fallback
from rtaa.model.command import Command, CommandPlan
from rtaa.model.reachable import ReachableSets, traffic_bounds
from rtaa.monitor.admissible import platform_values
from rtaa.monitor.base import MONITORS, Monitor, monitor_for, registered
from rtaa.outputs import SEED_RANGE
from rtaa.sim.env import MissionEnv, mission_env
from rtaa.sim.faults import FaultInjector, FaultStep
from rtaa.sim.planner import PLANNERS, Planner
from rtaa.sim.trace import StepRecord
from rtaa.sim.world import default_decisions
from rtaa.spec.limits import MAX_HORIZON
from rtaa.spec.mission import FaultSchedule, Mission

__all__ = [
    "DEFAULT_STEPS",
    "Episode",
    "EpisodeResult",
    "MonitorShield",
    "RunSettings",
    "run_episode",
]

DEFAULT_STEPS = 60
"""A round number of decisions for callers that want one; an episode's default
limit comes from its mission (`rtaa.sim.world.default_decisions`)."""




class MonitorShield(gymnasium.ActionWrapper, gymnasium.utils.RecordConstructorArgs):
    """Runs each command through the assurance `loop` and executes what it chose;
    ``info["assurance"]`` is the `AssuredStep`, ``info["decision"]`` its `Decision`."""

    def __init__(
        self,
        env: gymnasium.Env[Any, Any],
        loop: AssuranceLoop,
        on_decision: Callable[[Command, AssuredStep], None] | None = None,
    ) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(
            self, monitor=loop.monitor.name, fallback=loop.fallback.name
        )
        gymnasium.ActionWrapper.__init__(self, env)
        self.world = mission_env(env)
        """The world whose commands are judged."""
        self.loop = loop
        """The monitor and fallback, composed."""
        self.on_decision = on_decision
        """Called with the judged command and the loop's step at each decision, before
        the world moves (a campaign's oracle labels the command there)."""
        self.last: AssuredStep | None = None
        """The loop's step at the last decision."""

    @property
    def monitor(self) -> Monitor:
        """The loop's monitor."""
        return self.loop.monitor

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        """Reset the env and the loop (monitor and fallback)."""
        self.loop.reset()
        self.last = None
        return self.env.reset(seed=seed, options=options)

    def action(self, action: Any) -> Command | CommandPlan:
        """What the loop lets run: the command, a replacement, a verified fallback
        plan or the emergency law's command."""
        command = self.world.action_type.to_command(action)
        self.last = self.loop.step(self.world.decision_state(), command)
        if self.on_decision is not None:
            self.on_decision(command, self.last)
        return self.last.executed

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step with what the loop chose; ``info["assurance"]`` and ``info["decision"]``."""
        obs, reward, terminated, truncated, info = super().step(action)
        assert self.last is not None  # set by action()
        info["assurance"] = self.last
        info["decision"] = self.last.decision
        return obs, reward, terminated, truncated, info


@dataclass(frozen=True)
class RunSettings:
    """What to run a mission with (everything but the mission itself), checked once
    when built: `UnknownName` for a planner, fallback, monitor or traffic model that is
    not registered, `ConfigError` for a value out of range (the fault schedule's name
    is checked against the mission when the episode is built)."""

    schedule: str | FaultSchedule | None = None
    """Fault schedule (name in the mission, or one built by hand); None: no faults."""
    seed: int = 0
    """Episode seed: traffic and randomized fault activation; in `SEED_RANGE`."""
    steps: int | None = None
    """Most decision steps; None: until the episode ends, at most the mission's
    step limit (`rtaa.sim.world.default_decisions`, from its time budget)."""
    monitor: str = "none"
    """A registered monitor's name."""
    horizon: int | None = None
    """Overrides the mission's monitor horizon H (1 .. `MAX_HORIZON`); None: the spec's."""
    planner: str = "rule"
    """A registered planner's name (`rtaa.sim.planner.PLANNERS`)."""
    activation_delay: tuple[float, float] | None = None
    """Randomized fault onset, s after the activation formula first holds; None: at once."""
    traffic: str | None = None
    """Traffic model of predicting monitors (`rtaa.model.reachable.TRAFFIC_MODELS`);
    None: the monitor's default (sound reachable sets). The fallback predicts with
    the monitor's model."""
    fallback: str | None = None
    """A registered fallback's name (`rtaa.fallback.FALLBACKS`); None: the mission's
    ``fallback`` block (`Mission.fallback.kind`)."""
    deadline: float | None = None
    """The fallback's wall-clock deadline, s; None: the mission's (``fallback
    { deadline }``); ``math.inf`` records solve times without enforcing one, so the
    outcome does not depend on the machine's load (campaigns do this)."""

    def __post_init__(self) -> None:
        PLANNERS.lookup(self.planner)
        if self.fallback is not None:
            FALLBACKS.lookup(self.fallback)
        registered()  # the shipped monitors, imported on first use
        MONITORS.lookup(self.monitor)
        if self.traffic is not None:
            traffic_bounds(self.traffic)
        if self.steps is not None and self.steps < 1:
            raise ConfigError(f"steps must be at least 1, found {self.steps}")
        if self.horizon is not None and not 1 <= self.horizon <= MAX_HORIZON:
            raise ConfigError(f"horizon must be in 1 .. {MAX_HORIZON}, found {self.horizon}")
        low, high = SEED_RANGE
        if not low <= self.seed <= high:
            raise ConfigError(f"seed must lie in {low} .. {high}, found {self.seed}")
        if self.deadline is not None and not self.deadline >= 0:
            raise ConfigError(f"deadline must be ≥ 0 s, found {self.deadline}")


@dataclass(frozen=True)
class EpisodeResult:
    """How an episode ended and what the runtime assurance did on the way."""

    records: tuple[StepRecord, ...]
    cause: str | None
    """Why it ended ("success", "missed checkpoint", ...); None: stopped at the step limit."""

    @property
    def success(self) -> bool:
        """The mission was completed."""
        return self.cause == "success"

    @property
    def steps(self) -> int:
        """Decisions taken."""
        return len(self.records)

    @property
    def rejections(self) -> int:
        """Decisions where the monitor rejected the command."""
        return sum(r.rejected for r in self.records)

    @property
    def fallbacks(self) -> int:
        """Decisions where a fallback command was executed instead."""
        return sum(r.fallback for r in self.records)

    @property
    def emergencies(self) -> int:
        """Decisions where the emergency law ran (the fallback failed, overran its
        deadline, or its plan did not pass the monitor's check)."""
        return sum(r.emergency for r in self.records)

    @property
    def fault_steps(self) -> int:
        """Decisions with at least one fault active."""
        return sum(bool(r.faults) for r in self.records)

    @property
    def fault_rejections(self) -> int:
        """Rejections while a fault was active, for any reason (not the campaign's
        detection metric, which asks the oracle: `rtaa.bench.metrics`)."""
        return sum(r.rejected and bool(r.faults) for r in self.records)

    def verdict(self) -> str:
        """One line: the outcome with its cause, and the counts."""
        if self.cause is None:
            outcome = f"STOPPED after {self.steps} steps (mission unfinished)"
        elif self.success:
            outcome = f"SUCCESS after {self.steps} steps"
        else:
            outcome = f"FAILED ({self.cause}) after {self.steps} steps"
        return (
            f"{outcome}; rejections {self.rejections}, fallbacks {self.fallbacks}, "
            f"emergencies {self.emergencies}, fault-active steps {self.fault_steps}, "
            f"fault-active rejections {self.fault_rejections}"
        )


class Episode:
    """The wrapped world, its planner and its monitor for one run of a mission."""

    def __init__(
        self,
        mission: Mission,
        settings: RunSettings,
        *,
        render: bool = False,
        on_decision: Callable[[Command, AssuredStep], None] | None = None,
        planner: Planner | None = None,
    ) -> None:
        """Raises `UnknownName` (a KeyError) for a schedule the mission does not have,
        or a mission's fallback that is not registered; `on_decision` is
        `MonitorShield.on_decision`; `planner`, when given, is the command source
        instead of the settings' registered one (e.g. a user's own policy,
        `rtaa.sim.dqn.Sb3Planner`)."""
        self.mission = mission
        self.settings = settings
        self.world = MissionEnv(mission, render_mode="rgb_array" if render else None)
        env: gymnasium.Env[Any, Any] = self.world
        monitor = self._monitor()
        self.loop = AssuranceLoop(monitor, self._fallback(monitor), settings.deadline)
        """The monitor and the fallback, composed (Algorithm 1)."""
        env = MonitorShield(env, self.loop, on_decision)
        self.env = FaultInjector(env, settings.schedule, activation_delay=settings.activation_delay)
        if planner is None:
            planner = PLANNERS.lookup(settings.planner)(mission)
        self.planner = planner
        self.limit = settings.steps if settings.steps is not None else default_decisions(mission)

    def _monitor(self) -> Monitor:
        # The monitor alone looks H steps ahead; the world is unchanged.
        settings = self.settings
        return monitor_for(settings.monitor, self.mission, settings.horizon, settings.traffic)

    def _fallback(self, monitor: Monitor) -> Fallback:
        """The settings' fallback, else the mission's, predicting the other vehicles as
        the monitor does (its traffic model, when it has one)."""
        kind = self.settings.fallback or self.mission.fallback.kind
        traffic = getattr(monitor, "traffic", None) or self.settings.traffic
        # The monitor's mission: its horizon (H may be overridden) is what plans are checked over.
        deadline = self.settings.deadline
        return make_fallback(kind, monitor.mission, traffic=traffic, deadline=deadline)

    def render(self) -> np.ndarray:
        """The current frame (needs ``render=True``)."""
        frame = self.world.render()
        if frame is None:
            raise RuntimeError("Episode was built without render=True")
        return frame

    def run(
        self,
        on_step: Callable[[StepRecord], None] | None = None,
        *,
        on_start: Callable[[], None] | None = None,
    ) -> EpisodeResult:
        """Reset with the seed and drive until the episode ends or the step limit;
        `on_start` is called after the reset, `on_step` after every decision."""
        self.env.reset(seed=self.settings.seed)
        self.planner.reset()
        if on_start is not None:
            on_start()
        records: list[StepRecord] = []
        cause: str | None = None
        for step in range(self.limit):
            record = self._step(step)
            records.append(record)
            if on_step is not None:
                on_step(record)
            if record.cause is not None:
                cause = record.cause
                break
        return EpisodeResult(tuple(records), cause)

    def _step(self, step: int) -> StepRecord:
        state = self.world.decision_state()  # the one snapshot of this decision
        nominal = self.planner.plan(state)
        margins = platform_values(
            self.mission, state.x, state.y, state.speed, state.target_lane,
            ReachableSets.exact(state.others),
        )  # fmt: skip
        _, _, _, _, info = self.env.step(nominal)
        fault: FaultStep = info["fault"]
        assured: AssuredStep = info["assurance"]
        decision = assured.decision
        return StepRecord(
            step=step,
            time=state.time,
            ego=(state.x, state.y, state.heading, state.speed, state.lane),
            nominal=nominal,
            faults=fault.active,
            faulty=fault.faulty,
            decision=decision,
            executed=assured.command,
            assurance=assured,
            inp=state,  # what the loop judged: the fault injector and the shield read it too
            gap=float(margins.gap[0]),
            ttc=float(margins.ttc[0]),
            road_margin=float(margins.road_margin[0]),
            visited=tuple(info["visited"]),
            violations=tuple(info["violations"]),
            cause=info["cause"],
        )


def run_episode(mission: Mission, settings: RunSettings) -> EpisodeResult:
    """Run one episode of `mission` with `settings` (no rendering)."""
    return Episode(mission, settings).run()
