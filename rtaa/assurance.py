"""The assurance loop: the paper's Algorithm 1 as a whole — judge, fall back, verify, or brake.

At each decision instant `AssuranceLoop.step(inp, u_nom)`:

1. the monitor judges u_nom (`Monitor.decide`); accepted, u_nom runs;
2. rejected with the monitor's own correction (`Decision.replacement`, ORCA's
   adjusted command), that correction runs, unverified: the monitor made it;
3. rejected otherwise, the fallback solves (`Fallback.solve`) and its result is
   checked before it runs: with the monitor's own S_p ∩ S_m over the same H
   successors (`Monitor.check_plan`), the fallback's plan first (a
   command-level fallback's command as a held plan), then each of its
   `alternatives` in order; the first that passes runs. The OCP's own
   approximation of the world is never trusted on its own;
4. the emergency law (`rtaa.fallback.EmergencyLaw`: brake in lane to a safe
   gap) runs instead when the fallback raises, returns status "emergency",
   overruns its wall-clock `deadline`, returns no finite plan on the road, or
   no plan passes the check — and, the loop's own fail-safe, whenever the
   input or u_nom holds a non-finite number (whatever the monitor said:
   nothing computed from a NaN runs).

A monitor that does not predict (`check_plan` returns None: Simplex,
current-state) runs the fallback's result unverified; `AssuredStep.verified`
is then None. The loop never raises: an exception anywhere gives the
emergency law with the exception as its cause. `AssuredStep` records what
was decided, what ran and why, for the trace (`rtaa.sim.trace`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

from rtaa.errors import ConfigError
from rtaa.fallback import EmergencyLaw, Fallback, FallbackResult
from rtaa.model.command import Command, CommandPlan
from rtaa.model.state import MonitorInput, input_is_finite
from rtaa.monitor.base import Decision, Monitor, Violation

__all__ = ["AssuranceLoop", "AssuredStep", "Source"]

Source = Literal["nominal", "replacement", "fallback", "emergency"]
"""What ran: u_nom, the monitor's replacement, the fallback's result, or the emergency law."""


@dataclass(frozen=True)
class AssuredStep:
    """One decision of the assurance loop: the judgement, what ran and why."""

    decision: Decision
    """The monitor's decision on u_nom."""
    fallback: FallbackResult | None
    """The fallback result that ran (the plan that passed verification), or the
    primary result when none did; None when no fallback was asked."""
    verification: Decision | None
    """`check_plan` of the result that ran, or of the primary plan when none passed;
    None when nothing was checked."""
    emergency: bool
    """The emergency law ran."""
    cause: str | None
    """Why the emergency law ran ("non-finite input", "deadline 20 ms overrun (took
    31.2 ms)", "plan rejected: gap (S_p) at k=2, ...", "fallback raised: ..."); None
    otherwise."""
    executed: Command | CommandPlan
    """What the world executes this period: a command held, or a plan."""
    source: Source = "nominal"
    """Where `executed` came from."""
    verified: bool | None = None
    """True: the fallback's result passed the monitor's check; False: it did not (the
    emergency law ran); None: not checked (no fallback ran, a fallback that failed,
    or a monitor that does not predict)."""
    solve_time: float = math.nan
    """Wall-clock time of the fallback's solve as the loop measured it, s (NaN: none)."""
    kind: str | None = None
    """The registered name of the fallback asked; None when none was."""

    @property
    def command(self) -> Command:
        """The executed command at the period's first frame."""
        executed = self.executed
        return executed.first if isinstance(executed, CommandPlan) else executed


def _error(error: BaseException) -> str:
    return f"{type(error).__name__}: {error}"


class AssuranceLoop:
    """Compose a monitor and a fallback: what runs at each decision instant.

    `deadline` is the fallback's wall-clock budget, s (the mission's
    ``fallback { deadline }``, 20 ms by default); 0 sends every rejection to the
    emergency law.
    """

    def __init__(self, monitor: Monitor, fallback: Fallback, deadline: float | None = None) -> None:
        self.monitor = monitor
        """The judge (and, when it predicts, the verifier of plans)."""
        self.fallback = fallback
        """What runs after a rejection, once verified."""
        mission = monitor.mission
        self.deadline = mission.fallback.deadline if deadline is None else float(deadline)
        """The fallback's wall-clock budget, s."""
        if not self.deadline >= 0:
            raise ConfigError(f"the fallback deadline must be ≥ 0 s, found {self.deadline}")
        self.emergency_law = EmergencyLaw(mission)
        """The law that runs when nothing verified can: brake in lane to a safe gap."""

    def reset(self) -> None:
        """Forget the previous episode (monitor and fallback)."""
        self.monitor.reset()
        self.fallback.reset()

    def step(self, inp: MonitorInput, u_nom: Command) -> AssuredStep:
        """What runs at `inp` for the nominal command u_nom; never raises."""
        decision = self._judge(inp, u_nom)
        try:
            return self._respond(inp, u_nom, decision)
        except Exception as error:  # fail-safe: the loop always gives something to run
            return self._emergency(inp, decision, f"assurance loop raised: {_error(error)}")

    def _judge(self, inp: MonitorInput, u_nom: Command) -> Decision:
        try:
            return self.monitor.decide(inp, u_nom)
        except Exception as error:  # a monitor that cannot judge rejects
            violation = Violation(f"input: monitor raised {_error(error)}", "input", 0, math.nan)
            return Decision(False, u_nom, violation)

    def _respond(self, inp: MonitorInput, u_nom: Command, decision: Decision) -> AssuredStep:
        if not (input_is_finite(inp) and _finite(u_nom)):
            return self._emergency(inp, decision, "non-finite input")
        if decision.accepted:
            return AssuredStep(decision, None, None, False, None, u_nom)
        if decision.replacement is not None:
            replacement = decision.replacement
            if not self._on_the_road((replacement,)):
                return self._emergency(inp, decision, f"replacement {replacement} not on the road")
            return AssuredStep(decision, None, None, False, None, replacement, "replacement")
        return self._fall_back(inp, decision)

    def _fall_back(self, inp: MonitorInput, decision: Decision) -> AssuredStep:
        kind = self.fallback.name or type(self.fallback).__name__
        start = time.perf_counter()
        try:
            result = self.fallback.solve(inp)
        except Exception as error:
            elapsed = time.perf_counter() - start
            return self._emergency(inp, decision, f"fallback raised: {_error(error)}",
                                   solve_time=elapsed, kind=kind)
        elapsed = time.perf_counter() - start
        if result.status == "emergency":
            return self._emergency(inp, decision, result.cause or "fallback emergency",
                                   result, solve_time=elapsed, kind=kind)
        if not elapsed < self.deadline:
            cause = (f"deadline {self.deadline * 1e3:g} ms overrun "
                     f"(took {elapsed * 1e3:.3g} ms)")
            return self._emergency(inp, decision, cause, result, solve_time=elapsed, kind=kind)
        primary: Decision | None = None
        for candidate in (result, *result.alternatives):
            planned = candidate.plan.commands if candidate.plan is not None else (
                candidate.command,)
            if candidate.status == "emergency" or not self._on_the_road(planned):
                continue
            plan = candidate.plan if candidate.plan is not None else CommandPlan.held(
                candidate.command)
            check = self.monitor.check_plan(inp, plan)
            if check is None:  # the monitor does not predict: run the fallback as it is
                return AssuredStep(decision, candidate, None, False, None, candidate.executable,
                                   "fallback", None, elapsed, kind)
            if check.accepted:
                return AssuredStep(decision, candidate, check, False, None, candidate.executable,
                                   "fallback", True, elapsed, kind)
            primary = primary or check
        if primary is None:
            cause = "fallback returned no finite command on the road"
            return self._emergency(inp, decision, cause, result, solve_time=elapsed, kind=kind)
        cause = f"plan rejected: {primary.violation}"
        return self._emergency(inp, decision, cause, result, primary, False, elapsed, kind)

    def _on_the_road(self, commands: tuple[Command, ...]) -> bool:
        """Every command finite, its lane one of the road's."""
        lanes = self.monitor.mission.road.lanes
        return all(_finite(c) and 0 <= c.target_lane < lanes for c in commands)

    def _emergency(
        self,
        inp: MonitorInput,
        decision: Decision,
        cause: str,
        result: FallbackResult | None = None,
        verification: Decision | None = None,
        verified: bool | None = None,
        solve_time: float = math.nan,
        kind: str | None = None,
    ) -> AssuredStep:
        command = self.emergency_law.command(inp)
        return AssuredStep(decision, result, verification, True, cause, command, "emergency",
                           verified, solve_time, kind)


def _finite(command: object) -> bool:
    """A `Command` with a finite lane and target speed (anything else is not)."""
    try:
        return math.isfinite(command.target_lane + command.target_speed)  # type: ignore[attr-defined]
    except Exception:
        return False
