"""The ground-truth oracle: is a command admissible, judged by the real simulator?

A monitor predicts successors with a model and bounds on the other vehicles;
the oracle instead clones the world (`MissionEnv.clone`) and holds the command
for H decision periods in highway-env itself, with the other vehicles doing
what they really do. The command is *admissible* iff every real successor
(x_{t+k}, z_{t+k}), k = 1..H, lies in A = S_p ∩ S_m:

- S_p: no collision, and the gap, TTC and road-margin limits of
  `mission.platform` (`rtaa.monitor.admissible.platform_violation`, the other
  vehicles known exactly);
- S_m: the mission automaton not rejecting — it is stepped at every frame,
  so a restricted entry or a missed checkpoint between two successors counts —
  and the mission still completable from the successor
  (`rtaa.monitor.admissible.mission_violation`, the feasibility bound).

The S_p and S_m definitions are the monitor's own (`rtaa.monitor.admissible`);
only the successors differ. A successor at which the episode ends in success,
or is truncated (road end), has nothing after it to check. The original env
is never touched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

from rtaa.model.command import Command
from rtaa.model.state import MonitorInput
from rtaa.monitor.admissible import current_sample, mission_violation, platform_violation
from rtaa.monitor.base import Violation
from rtaa.sim.env import MissionEnv
from rtaa.spec.automaton import MissionState

__all__ = ["OracleLabel", "label_command"]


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


def _successor_violation(world: MissionEnv, k: int, crashed: bool) -> Violation | None:
    """Why the clone's current state, successor k, lies outside S_p ∩ S_m (None: inside)."""
    mission = world.mission
    if crashed:
        return Violation("collision", "S_p", k, -math.inf)
    state = cast(MonitorInput, world.world_state())  # the fields of MonitorInput
    found = platform_violation(
        mission, state.x, state.y, state.speed, state.target_lane, state.others, step=k
    )
    if found is not None:
        return found
    z = cast(MissionState, state.mission_state)  # the env always carries its automaton state
    return mission_violation(mission, z, current_sample(mission, state), step=k)


def _ended(cause: str, k: int) -> Violation:
    if cause in ("collision", "off-road"):
        return Violation(cause, "S_p", k, -math.inf)
    return Violation(cause, "S_m", k, -math.inf)


def label_command(env: MissionEnv, command: Command, horizon: int | None = None) -> OracleLabel:
    """Label `command` at `env`'s current state by holding it for `horizon` decisions
    (default: the mission's monitor horizon H) in a clone of the world."""
    h = env.mission.monitor.horizon if horizon is None else horizon
    if h < 1:
        raise ValueError(f"horizon must be ≥ 1, found {h}")
    world = env.clone()
    checked = 0
    for k in range(1, h + 1):
        _, _, terminated, truncated, info = world.step(command)
        checked = k
        found = _successor_violation(world, k, bool(info["crashed"]))
        if found is None and terminated and info["cause"] != "success":
            found = _ended(info["cause"], k)  # a failure the checks above did not name
        if found is not None:
            return OracleLabel(False, found, checked, h)
        if terminated or truncated:
            break  # success or the road's end: no successor after this one
    return OracleLabel(True, None, checked, h)
