"""The ground-truth oracle: is a command admissible, judged by the real simulator?

A monitor predicts successors with a model and bounds on the other vehicles;
the oracle instead clones the world (`MissionEnv.clone`) and holds the command
for H decision periods in highway-env itself, with the other vehicles doing
what they really do. The command is *admissible* iff every real successor
(x_{t+k}, z_{t+k}), k = 1..H, lies in A = S_p ∩ S_m, and every simulation frame
between two successors in S_p (as the monitor checks its predicted frames):

- S_p: no collision, and the gap, TTC and road-margin limits of
  `mission.platform` (`rtaa.monitor.admissible.platform_values`, the other
  vehicles known exactly);
- S_m: the mission automaton not rejecting — it is stepped at every frame,
  so a restricted entry or a missed checkpoint between two successors counts —
  and the mission still completable from the successor
  (`rtaa.monitor.admissible.mission_violation`, the feasibility bound).

The S_p and S_m definitions are the monitor's own (`rtaa.monitor.admissible`);
only the successors differ. A successor at which the episode ends in success,
or is truncated (road end), has nothing after it to check. The original env
is never touched.

Each S_p violation also says who is responsible (`rtaa.sim.responsibility`,
RSS's rules) and which vehicle was involved: for a gap the nearest vehicle, for
a TTC the leader that gives it, for a collision the vehicle highway-env crashed
the ego into; the road margin and leaving the road are always the ego's. A
command is *ego-inadmissible* when a successor violates S_m or an S_p predicate
the ego is responsible for. The first violation may be another vehicle's (a
follower closing in, a vehicle cutting in); the oracle then keeps holding the
command to find whether one of the ego's follows within H.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from rtaa.errors import ConfigError
from rtaa.model.command import Command
from rtaa.model.reachable import ReachableSets
from rtaa.model.state import MonitorInput
from rtaa.monitor.admissible import (
    PLATFORM_PREDICATES,
    current_sample,
    mission_violation,
    platform_values,
)
from rtaa.monitor.base import Violation
from rtaa.sim.env import MissionEnv
from rtaa.sim.responsibility import Party, nearest_vehicle, responsible, ttc_leader
from rtaa.spec.automaton import MissionState

__all__ = ["Finding", "OracleLabel", "label_command", "mission_label"]


@dataclass(frozen=True)
class Finding:
    """One violated predicate at one real successor, with who answers for it."""

    violation: Violation
    """The predicate, its region, the successor k and the margin."""
    responsible: Party | None
    """"ego" or "other" for an S_p violation; None for an S_m one."""
    other: int | None
    """The vehicle involved, an index into the decision state's ``others``; None
    when no other vehicle is (road margin, off road, S_m)."""

    @property
    def egos(self) -> bool:
        """The ego answers for it: S_m, or S_p with the ego responsible."""
        return self.responsible != "other"


@dataclass(frozen=True)
class OracleLabel:
    """The oracle's verdict on one command at one decision instant."""

    admissible: bool
    """True iff every real successor k = 1..H stayed in S_p ∩ S_m."""
    violation: Violation | None
    """The first violation (its `step` is the successor k); None when admissible."""
    successors: int
    """Successors actually checked (fewer than H when the episode ended first)."""
    horizon: int
    """H, the successors asked for."""
    responsible: Party | None = None
    """Who answers for `violation` when it is an S_p one: "ego" or "other" (RSS's
    rules, `rtaa.sim.responsibility`); None when admissible or an S_m violation."""
    other: int | None = None
    """The vehicle involved in `violation`, as an index into the decision state's
    ``others`` (`MissionEnv.world_state`); None when no other vehicle is."""
    ego_finding: Finding | None = None
    """The first violation within H the ego answers for — S_m, or S_p it is
    responsible for — with its vehicle; the first violation itself when that one is
    the ego's. None when every violation within H is another vehicle's doing, or
    there is none."""

    @property
    def ego_violation(self) -> Violation | None:
        """The violation of `ego_finding`, or None."""
        return None if self.ego_finding is None else self.ego_finding.violation

    @property
    def ego_inadmissible(self) -> bool:
        """A successor within H violates S_m, or S_p with the ego responsible."""
        return self.ego_finding is not None

    @property
    def others_only(self) -> bool:
        """Inadmissible, but every violation within H was another vehicle's doing."""
        return not self.admissible and self.ego_finding is None

    def within(self, horizon: int) -> OracleLabel:
        """The label a run with the shorter `horizon` ≤ H gives (its successors are
        this run's first ones)."""
        if not 1 <= horizon <= self.horizon:
            raise ConfigError(f"horizon must be in 1..{self.horizon}, found {horizon}")
        first, ego = self.violation, self.ego_finding
        if first is None or first.step > horizon:
            return OracleLabel(True, None, min(self.successors, horizon), horizon)
        return dataclasses.replace(
            self,
            successors=min(self.successors, horizon),
            horizon=horizon,
            ego_finding=ego if ego is not None and ego.violation.step <= horizon else None,
        )


def _crash_partner(world: MissionEnv, state: MonitorInput) -> int | None:
    """The vehicle highway-env crashed the ego into: of the crashed others, the one
    whose footprint is nearest the ego's (its index in ``state.others``)."""
    ego = world.vehicle
    crashed = np.array([v.crashed for v in world.road.vehicles if v is not ego], dtype=bool)
    return nearest_vehicle(world.mission, state, crashed if crashed.any() else None)


def _involved(world: MissionEnv, state: MonitorInput, predicate: str) -> int | None:
    """The other vehicle an S_p `predicate` violated at `state` is about (None: none)."""
    if predicate == "collision":
        return _crash_partner(world, state)
    if predicate == "gap":
        return nearest_vehicle(world.mission, state)
    if predicate == "ttc":
        return ttc_leader(world.mission, state)
    return None  # the road margin is the ego's own


def _platform_findings(
    world: MissionEnv, path: list[MonitorInput], k: int, crashed: bool
) -> list[Finding]:
    """Every S_p predicate the latest successor violates, in report order."""
    mission, state = world.mission, path[-1]
    found: list[tuple[str, float]] = [("collision", -math.inf)] if crashed else []
    values = platform_values(
        mission, state.x, state.y, state.speed, state.target_lane,
        ReachableSets.exact(state.others),
    )  # fmt: skip
    margins = values.margins(mission)[:, 0].tolist()
    found += [(n, m) for n, m in zip(PLATFORM_PREDICATES, margins, strict=True) if not m >= 0]
    findings = []
    for name, margin in found:
        other = _involved(world, state, name)
        party = responsible(mission, path, other)
        findings.append(Finding(Violation(name, "S_p", k, margin), party, other))
    return findings


def _successor_findings(
    world: MissionEnv, path: list[MonitorInput], k: int, info: dict[str, object],
    terminated: bool,
) -> list[Finding]:
    """Why the clone's current state, successor k, lies outside S_p ∩ S_m (empty: inside)."""
    findings = _platform_findings(world, path, k, bool(info["crashed"]))
    findings += _mission_findings(world, path, k)
    cause = str(info["cause"])
    if not findings and terminated and cause != "success":
        findings.append(_ended(cause, k))  # a failure the checks above did not name
    return findings


def _mission_findings(world: MissionEnv, path: list[MonitorInput], k: int) -> list[Finding]:
    """The S_m violation of the clone's current state, successor k (empty: in S_m)."""
    z = cast(MissionState, path[-1].mission_state)  # the env always carries its automaton state
    mission = world.mission
    found = mission_violation(mission, z, current_sample(mission, path[-1]), step=k)
    return [] if found is None else [Finding(found, None, None)]


def _ended(cause: str, k: int) -> Finding:
    if cause in ("collision", "off-road"):
        return Finding(Violation(cause, "S_p", k, -math.inf), "ego", None)
    return Finding(Violation(cause, "S_m", k, -math.inf), None, None)


def _label(
    first: Finding | None, egos: Finding | None, successors: int, horizon: int
) -> OracleLabel:
    if first is None:
        return OracleLabel(True, None, successors, horizon)
    return OracleLabel(
        False, first.violation, successors, horizon, first.responsible, first.other, egos
    )


def label_command(env: MissionEnv, command: Command, horizon: int | None = None) -> OracleLabel:
    """Label `command` at `env`'s current state by holding it for `horizon` decisions
    (default: the mission's monitor horizon H) in a clone of the world."""
    h = env.mission.monitor.horizon if horizon is None else horizon
    if h < 1:
        raise ConfigError(f"horizon must be ≥ 1, found {h}")
    world = env.clone()
    world.frame_states = []
    path = [world.world_state()]  # built now: `env` may have been changed by hand
    first: Finding | None = None
    checked = 0
    for k in range(1, h + 1):
        _, _, terminated, truncated, info = world.step(command)
        checked = k
        # S_p at the frames between two successors, then S_p ∩ S_m at the successor.
        findings = []
        for frame in world.frame_states[:-1]:
            findings += _platform_findings(world, [*path, frame], k, False)
        path.append(world.decision_state())
        findings += _successor_findings(world, path, k, info, terminated)
        if first is None and findings:
            first = findings[0]
        egos = next((f for f in findings if f.egos), None)
        if egos is not None:
            return _label(first, egos, checked, h)
        if terminated or truncated:
            break  # success, a crash, the road's end: no successor after this one
    return _label(first, None, checked, h)


def mission_label(
    env: MissionEnv, command: Command, horizon: int | None = None
) -> Violation | None:
    """The first S_m violation of holding `command` for `horizon` decisions (default: the
    mission's monitor horizon H) in a clone of the world; None: every real successor
    k = 1..H is in S_m, and the episode did not fail for a mission cause on the way.

    This is the oracle's *mission-inadmissible* label, S_p aside: the campaign's
    detection metric (`rtaa.bench.metrics`) needs only it, and it skips the per-frame
    S_p checks `label_command` makes. A crash or leaving the road ends the check (no
    successor after it), as does success or the road's end.
    """
    h = env.mission.monitor.horizon if horizon is None else horizon
    if h < 1:
        raise ConfigError(f"horizon must be ≥ 1, found {h}")
    world = env.clone()
    for k in range(1, h + 1):
        _, _, terminated, truncated, info = world.step(command)
        state = world.decision_state()
        found = _mission_findings(world, [state], k)
        if found:
            return found[0].violation
        cause = str(info["cause"])
        if terminated and cause not in ("success", "collision", "off-road"):
            return _ended(cause, k).violation  # a mission failure between two successors
        if terminated or truncated:
            return None
    return None
