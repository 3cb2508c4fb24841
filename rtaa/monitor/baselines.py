"""Platform-level baselines: no assurance (``"none"``) and Simplex (``"simplex"``).

Neither reads mission progress (visited checkpoints, the automaton state,
time, fuel) except to refuse non-finite numbers, so neither can detect a
mission fault: that is the point of comparing with them.

Simplex (Seto et al. 1998; the driving variant of Chen et al. 2022) switches
between the planner (the advanced controller) and a safety controller on the
platform-safety margins of the *current* state — gap, TTC and road margin, as
S_p defines them — never on a prediction. With l the mission's S_p limit:

* planner → safety when any margin drops below its switching threshold
  l + switch_* (the switching margin lets the safety controller take over
  before S_p itself is violated);
* safety → planner only after the state has been inside the tighter recovery
  envelope (every margin ≥ l + recover_*) at every decision for at least
  `dwell` seconds, i.e. at ⌈dwell / Δ⌉ + 1 consecutive decisions, Δ the
  decision period. A decision outside the recovery envelope restarts the count.

Defaults (`SimplexThresholds`): switching at gap < l + 2 m, TTC < l + 1 s,
road margin < l + 0.25 m; recovery at gap ≥ l + 5 m, TTC ≥ l + 2 s, road
margin ≥ l + 0.4 m (a lane-centred 2 m wide vehicle in an edge lane of a 4 m
lane has 1 m); dwell 2 s.

The monitor only judges: it rejects while in safety mode, and the assurance
loop (`rtaa.assurance`) then runs the mission's fallback as the safety
controller. It does not predict, so it does not check the fallback's plans.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Literal

from rtaa.errors import ConfigError
from rtaa.model.command import Command
from rtaa.model.reachable import ReachableSets
from rtaa.model.state import MonitorInput, input_is_finite
from rtaa.monitor.admissible import PLATFORM_PREDICATES, platform_values
from rtaa.monitor.base import Decision, Monitor, Violation, register_monitor
from rtaa.monitor.validate import reject_malformed
from rtaa.spec.mission import Mission

__all__ = ["NoAssurance", "SimplexMonitor", "SimplexThresholds", "platform_margins"]

PREDICATES = PLATFORM_PREDICATES
"""The S_p predicates, in the order a violation is reported."""


def platform_margins(inp: MonitorInput, mission: Mission) -> dict[str, float]:
    """Signed margin of the current state to each S_p limit (value − limit), m or s.

    The S_p quantities are `rtaa.monitor.admissible`'s, with the other vehicles
    seen exactly, so Simplex and the successor-safe monitor agree on S_p; TTC
    counts the ego's lane and the target lane of the command being held.
    """
    sets = ReachableSets.exact(inp.others)
    values = platform_values(mission, inp.x, inp.y, inp.speed, inp.target_lane, sets)
    margins = values.margins(mission)[:, 0].tolist()
    return dict(zip(PREDICATES, margins, strict=True))


@register_monitor("none")
class NoAssurance(Monitor):
    """No runtime assurance: every command runs as the planner emitted it.

    Exempt from the fail-safe rule by definition — it accepts non-finite input
    too, which is what running without a monitor means.
    """

    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        """Accept u_nom."""
        return Decision(accepted=True, nominal=u_nom)


@dataclass(frozen=True)
class SimplexThresholds:
    """Simplex's switching and recovery margins, on top of the mission's S_p limits."""

    switch_gap: float = 2.0
    """Switch to the safety controller when gap < platform.gap + this, m."""
    switch_ttc: float = 1.0
    """... or when TTC < platform.ttc + this, s."""
    switch_road_margin: float = 0.25
    """... or when road margin < platform.road_margin + this, m."""
    recover_gap: float = 5.0
    """Recovery envelope: gap ≥ platform.gap + this, m."""
    recover_ttc: float = 2.0
    """... and TTC ≥ platform.ttc + this, s."""
    recover_road_margin: float = 0.4
    """... and road margin ≥ platform.road_margin + this, m."""
    dwell: float = 2.0
    """How long the state must stay in the recovery envelope before the planner returns, s."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not value >= 0:
                raise ConfigError(f"simplex threshold {f.name} must be ≥ 0, found {value}")
        for name in PREDICATES:
            switch, recover = self.switching(name), self.recovery(name)
            if recover < switch:
                raise ConfigError(
                    f"recovery envelope must be inside the switching one: recover_{name} "
                    f"{recover} < switch_{name} {switch}"
                )

    def switching(self, predicate: str) -> float:
        """The switching margin of an S_p predicate."""
        return float(getattr(self, f"switch_{predicate}"))

    def recovery(self, predicate: str) -> float:
        """The recovery margin of an S_p predicate."""
        return float(getattr(self, f"recover_{predicate}"))


@register_monitor("simplex")
class SimplexMonitor(Monitor):
    """Simplex platform RTA: planner or safety controller, switched on current S_p margins.

    Options (keyword arguments of `make_monitor`): the fields of `SimplexThresholds`.
    While the safety controller is in control, every command is rejected (the
    assurance loop runs the fallback).
    """

    def __init__(self, mission: Mission, **thresholds: float):
        super().__init__(mission)
        self.thresholds = SimplexThresholds(**thresholds)
        self.dwell_decisions = math.ceil(self.thresholds.dwell / mission.monitor.step - 1e-9) + 1
        """Consecutive decisions inside the recovery envelope that return control."""
        self._mode: Literal["planner", "safety"] = "planner"
        self._recovered = 0

    @property
    def mode(self) -> Literal["planner", "safety"]:
        """Who is in control: "planner" (u_nom runs) or "safety" (the fallback runs)."""
        return self._mode

    def reset(self) -> None:
        """Start the next episode with the planner in control."""
        self._mode, self._recovered = "planner", 0

    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        """Accept u_nom while the planner is in control; reject it while the safety
        controller is."""
        if (malformed := reject_malformed(inp, u_nom, self.mission)) is not None:
            return malformed
        start = time.perf_counter()
        if not (input_is_finite(inp) and u_nom.is_finite()):
            self._mode, self._recovered = "safety", 0
            return self._reject(inp, u_nom, Violation("input", "input", 0, -math.inf), start)
        margins = platform_margins(inp, self.mission)
        if self._mode == "planner":
            broken = _first_below(margins, self.thresholds.switching)
            if broken is None:
                return Decision(True, u_nom, elapsed=time.perf_counter() - start)
            self._mode, self._recovered = "safety", 0
            return self._reject(inp, u_nom, broken, start)
        unrecovered = _first_below(margins, self.thresholds.recovery)
        if unrecovered is not None:
            self._recovered = 0
            return self._reject(inp, u_nom, unrecovered, start)
        self._recovered += 1
        if self._recovered >= self.dwell_decisions:
            self._mode, self._recovered = "planner", 0
            return Decision(True, u_nom, elapsed=time.perf_counter() - start)
        remaining = (self.dwell_decisions - self._recovered) * self.mission.monitor.step
        return self._reject(inp, u_nom, Violation("dwell", "S_p", 0, -remaining), start)

    def _reject(
        self, inp: MonitorInput, u_nom: Command, violation: Violation, start: float
    ) -> Decision:
        return Decision(False, u_nom, violation=violation, elapsed=time.perf_counter() - start)


def _first_below(margins: dict[str, float], threshold: Callable[[str], float]) -> Violation | None:
    """The first S_p predicate whose margin is below `threshold(predicate)`, as a Violation
    whose margin is measured from that threshold."""
    for name in PREDICATES:
        limit = threshold(name)
        if margins[name] < limit:
            return Violation(name, "S_p", 0, margins[name] - limit)
    return None
