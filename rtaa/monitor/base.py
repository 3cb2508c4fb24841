"""The one interface every monitor has, its `Decision`, and the registry.

A monitor judges a nominal command u_nom at (x_t, z_t) *before* it executes:
``decide(inp, u_nom) -> Decision``. Every monitor of the benchmark — the
successor-safe monitor and each baseline — implements it, so a campaign swaps
them by name (`make_monitor`), never by an if/elif chain.

A monitor only judges. What runs after a rejection is the assurance loop's
business (`rtaa.assurance`): it runs the fallback and, with a monitor that
predicts, checks the fallback's plan with the same S_p ∩ S_m
(`Monitor.check_plan`) before it executes. The one exception is a monitor that
corrects the command itself (ORCA's adjusted velocity): its
`Decision.replacement` runs instead of a fallback.
"""

from __future__ import annotations

import dataclasses
import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from rtaa.model.command import Command, CommandPlan
from rtaa.model.state import MonitorInput
from rtaa.registry import Registry
from rtaa.spec.mission import Mission

__all__ = [
    "MONITORS",
    "Decision",
    "Monitor",
    "MonitorOptions",
    "TrafficOptions",
    "Violation",
    "make_monitor",
    "register_monitor",
    "registered",
]


@dataclass(frozen=True)
class Violation:
    """The first predicate a predicted successor violated."""

    predicate: str
    """What was violated: "gap", "ttc", "road_margin", "checkpoint A missed",
    "restricted R1", "budget.time", "feasibility goal", "rule NAME", "input", ..."""
    region: Literal["S_p", "S_m", "input"]
    """Which admissible set it belongs to ("input": the input itself was bad)."""
    step: int
    """k: the successor (1..H) where it was found; 0 for the current state."""
    margin: float
    """Signed distance to the limit in the predicate's unit; < 0 means violated."""

    def __str__(self) -> str:
        return f"{self.predicate} ({self.region}) at k={self.step}, margin {self.margin:+.3g}"


@dataclass(frozen=True)
class Decision:
    """What a monitor decided about one nominal command, and why."""

    accepted: bool
    """True iff u_nom is admissible (executed as is)."""
    nominal: Command
    """u_nom (or a plan's first command), as judged."""
    violation: Violation | None = None
    """The first violated predicate (None when accepted)."""
    successors: np.ndarray | None = None
    """Predicted ego successors (H, state) under u_nom, when the monitor predicts."""
    elapsed: float = 0.0
    """Seconds the decision took (prediction and checks, not the fallback)."""
    replacement: Command | None = None
    """A rejecting monitor's own correction of u_nom (ORCA's adjusted command), run
    instead of the fallback; None for monitors that only judge."""

    @property
    def reason(self) -> str:
        """One line for a trace or a terminal."""
        return "accepted" if self.accepted else f"rejected: {self.violation}"


@dataclass(frozen=True)
class MonitorOptions:
    """The options a run sets on a monitor besides its mission: none (the base of
    every monitor's `Monitor.Options`)."""

    def keywords(self) -> dict[str, object]:
        """The options as the monitor's constructor takes them, by keyword."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True)
class TrafficOptions(MonitorOptions):
    """The options of a monitor that predicts the other vehicles."""

    traffic: str | None = None
    """A name of `rtaa.model.reachable.TRAFFIC_MODELS`; None: the monitor's default."""


class Monitor(ABC):
    """A runtime monitor: judge each command before it executes."""

    name: ClassVar[str] = ""
    """The name it is registered under."""
    Options: ClassVar[type[MonitorOptions]] = MonitorOptions
    """The options a run may set on it (`monitor_for`), a typed dataclass whose fields
    its constructor takes by keyword."""

    def __init__(self, mission: Mission) -> None:
        self.mission = mission

    @abstractmethod
    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        """Accept u_nom, or reject it with the reason (a monitor only judges)."""

    def check_plan(self, inp: MonitorInput, plan: CommandPlan) -> Decision | None:
        """Judge a fallback's plan with this monitor's own admissible sets: the
        `Decision` of executing `plan` from `inp`, or None when this monitor does
        not predict (the assurance loop then runs the plan unverified)."""
        return None

    def reset(self) -> None:  # noqa: B027 - stateless monitors need no reset
        """Forget everything about the previous episode."""


MONITORS: Registry[type[Monitor]] = Registry("monitor")
"""Every registered monitor class, by name."""

register_monitor = MONITORS.register
"""Class decorator: register a monitor under a name."""


_BUILTINS = ("rtaa.monitor.baselines", "rtaa.monitor.orca", "rtaa.monitor.successor")
"""Modules whose import registers the monitors rtaa ships (imported on first use,
so that `rtaa.fallback` can import `rtaa.model.state` without a cycle)."""


def registered() -> dict[str, type[Monitor]]:
    """Every monitor rtaa ships plus any registered since, by name."""
    for module in _BUILTINS:
        importlib.import_module(module)
    return MONITORS


def make_monitor(name: str, mission: Mission, **options: object) -> Monitor:
    """A new monitor of the registered kind `name` for `mission`."""
    registered()
    return MONITORS.lookup(name)(mission, **options)


def monitor_for(
    name: str, mission: Mission, horizon: int | None = None, traffic: str | None = None
) -> Monitor:
    """`make_monitor` as a run asks for it: `horizon` (None: the spec's) overrides the
    mission's H for the monitor alone, and `traffic` reaches the monitors whose
    `Monitor.Options` are `TrafficOptions` (the others ignore it)."""
    if horizon is not None:
        mission = dataclasses.replace(
            mission, monitor=dataclasses.replace(mission.monitor, horizon=horizon))
    registered()  # the shipped monitors, imported on first use
    kind = MONITORS.lookup(name)
    options = kind.Options()
    if isinstance(options, TrafficOptions):
        options = dataclasses.replace(options, traffic=traffic)
    return kind(mission, **options.keywords())
