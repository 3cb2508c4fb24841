"""The one interface every fallback has, its `FallbackResult`, and the registry.

A fallback is the controller that runs when a monitor rejects the nominal
command u_nom: ``solve(inp) -> FallbackResult``. It always returns — a
fallback that cannot compute its law (non-finite input, solver failure,
missed deadline) returns the emergency law's command
(`rtaa.fallback.emergency`), with status ``"emergency"`` and the cause.

A command-level fallback (the paper's conservative law) fills `command`; an
optimal-control fallback also fills `plan`, the commands it planned one per
fallback step, which the world executes as planned (`rtaa.model.CommandPlan`),
and `command` with the plan's first command. The assurance loop
(`rtaa.assurance`) checks either with the monitor before it runs.
Fallbacks are registered by name (`register_fallback`) and built by name
(`make_fallback`), as `Mission.fallback.kind` asks.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from rtaa.model.command import Command, CommandPlan
from rtaa.model.reachable import TrafficBounds, traffic_bounds
from rtaa.model.state import MonitorInput, input_is_finite, physical_state_is_finite
from rtaa.registry import Registry
from rtaa.spec.mission import Mission

__all__ = [
    "FALLBACKS",
    "Fallback",
    "FallbackResult",
    "input_is_finite",
    "make_fallback",
    "physical_state_is_finite",
    "register_fallback",
]


@dataclass(frozen=True)
class FallbackResult:
    """What a fallback decided to do at one decision instant."""

    command: Command
    """The high-level command to execute (always finite, its lane on the road); the
    plan's first command when there is a plan."""
    status: Literal["ok", "held", "emergency"] = "ok"
    """"ok": the law's own plan (an optimiser's meets its constraints); "held": a command
    held, offered unoptimised for the loop to check (`MPCSettings.held_commands`);
    "emergency": the law could not be computed and the emergency command was returned."""
    cause: str | None = None
    """Why the result is an emergency ("non-finite input", "solver failed: …",
    "deadline 20 ms overrun", ...), or why a "held" one stands in for a plan; None
    when the status is ok."""
    plan: CommandPlan | None = None
    """The planned commands, one per fallback step, for fallbacks that plan; None for
    command-level fallbacks (the world then holds `command`)."""
    predicted: np.ndarray | None = None
    """The fallback's own prediction of the plan: the state (x, y, heading, speed,
    fuel used) at the end of each planned step, (N, 5); None without a plan."""
    cost: float = math.nan
    """The plan's objective value (NaN for fallbacks that optimise nothing)."""
    iterations: int = 0
    """Solver iterations spent (0 for closed-form laws)."""
    alternatives: tuple[FallbackResult, ...] = ()
    """Other admissible-looking plans the fallback found, best first. The assurance
    loop checks this result's plan first, then these in order, and runs the first
    that passes the monitor's own S_p ∩ S_m check."""
    diagnostics: Mapping[str, float] = field(default_factory=dict)
    """Named quantities that explain the result (e.g. the leader's gap), SI units."""
    elapsed: float = 0.0
    """Seconds the fallback took."""

    @property
    def executable(self) -> Command | CommandPlan:
        """What the world executes: the plan when there is one, else the command."""
        return self.plan if self.plan is not None else self.command


class Fallback(ABC):
    """A fallback controller: what to run instead of a rejected command."""

    name: ClassVar[str] = ""
    """The name it is registered under."""
    takes_deadline: ClassVar[bool] = False
    """Whether it accepts a ``deadline`` option (a wall-clock budget it stops searching
    at); `make_fallback` hands it the run's."""

    def __init__(self, mission: Mission, traffic: TrafficBounds | str | None = None) -> None:
        self.mission = mission
        self.traffic = traffic_bounds(traffic)
        """How the fallback predicts the other vehicles: the monitor's traffic model,
        so that a plan is made against what it will be checked against."""

    @abstractmethod
    def solve(self, inp: MonitorInput) -> FallbackResult:
        """The fallback's action at `inp`; never raises on bad input (emergency instead)."""

    def command(self, inp: MonitorInput) -> Command:
        """The command of `solve(inp)` (convenience for command-level callers)."""
        return self.solve(inp).command

    def reset(self) -> None:  # noqa: B027 - stateless fallbacks need no reset
        """Forget everything about the previous episode."""


FALLBACKS: Registry[type[Fallback]] = Registry("fallback")
"""Every registered fallback class, by name."""

register_fallback = FALLBACKS.register
"""Class decorator: register a fallback under a name."""


def make_fallback(
    name: str,
    mission: Mission,
    traffic: TrafficBounds | str | None = None,
    *,
    deadline: float | None = None,
    **options: object,
) -> Fallback:
    """A new fallback of the registered kind `name` for `mission`, predicting the other
    vehicles with `traffic` (a `TrafficBounds`, a name of `TRAFFIC_MODELS`, or None for
    the default). `deadline` is the run's wall-clock budget for one solve, s (the
    assurance loop's; None: the mission's): a fallback that `takes_deadline` stops
    searching at it, so that a run whose loop does not enforce a deadline
    (``math.inf``) does not depend on the machine's load through its fallback either."""
    kind = FALLBACKS.lookup(name)
    if deadline is not None and kind.takes_deadline:
        options = {"deadline": deadline, **options}
    return kind(mission, traffic, **options)
