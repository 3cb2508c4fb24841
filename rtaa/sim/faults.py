"""Mission-command fault injection: when faults are active, and the wrapper that applies them.

A fault F = (τ, a, d, s, h) of a schedule (`rtaa.spec.mission.FaultSpec`) corrupts
the planner's command u_nom, nothing else: the world, the observation and the
monitor are untouched. What each fault does to the command is its fault model
(`rtaa.sim.fault_models`, re-exported here). `FaultInjector` is the gymnasium
wrapper that decides, at each decision, which faults of a schedule are active
(activation formula on the current mission sample, randomized onset, duration)
and corrupts the command accordingly, recording what it changed in ``info``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from rtaa.errors import ConfigError
from rtaa.model.command import Command
from rtaa.monitor.admissible import current_sample
from rtaa.sim.env import mission_env
from rtaa.sim.fault_models import (
    FAULT_MODELS,
    BoundaryGrazing,
    CheckpointBypass,
    DelayedApproach,
    FaultModel,
    InefficientReroute,
    Proximity,
    SpeedFault,
    Traversal,
    fault_model,
    register_fault_model,
)
from rtaa.spec.formula import Sample
from rtaa.spec.mission import FaultSchedule, FaultSpec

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
    "fault_model",
    "register_fault_model",
]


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
        self.world = mission_env(env)
        """The world whose commands are corrupted."""
        mission = self.world.mission
        if isinstance(schedule, str):
            schedule = mission.schedule(schedule)
        self.mission = mission
        self.schedule = schedule
        if activation_delay is not None and not 0 <= activation_delay[0] <= activation_delay[1]:
            raise ConfigError(f"activation_delay must be 0 ≤ low ≤ high, found {activation_delay}")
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
        """The faulty command for the planner's `action` at the decision instant
        (the world's `decision_state`)."""
        nominal = self.world.action_type.to_command(action)
        state = self.world.decision_state()
        sample = current_sample(self.mission, state)
        active = [clock.fault for clock in self.clocks if clock.update(sample)]
        faulty = nominal
        for fault in active:
            faulty = fault_model(fault.kind, fault.severity).corrupt(
                faulty, state, fault, self.mission)
        self.last = FaultStep(tuple(f.name for f in active), nominal, faulty)
        return faulty

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        """Step with the faulty command; ``info["fault"]`` says what was changed."""
        obs, reward, terminated, truncated, info = super().step(action)
        info["fault"] = self.last
        return obs, reward, terminated, truncated, info
