"""`PilotEnv`: the mission world as a learned pilot trains in it.

A gymnasium `Env` around `MissionEnv` whose spaces are the pilot's
(`rtaa.sim.policy`: the normalised observation and the 12 discrete commands),
with a reward that encodes the mission (`PilotReward`). Each reset draws one of
its missions and a traffic scale from the env's own generator, then resets
that mission's `MissionEnv` with a seed drawn from the same generator and
``vehicles_count`` = round(scale × the spec's count): a fixed reset seed fixes
the whole sequence of episodes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from rtaa.errors import ConfigError
from rtaa.sim.env import MissionEnv
from rtaa.sim.policy import PilotObservation, action_command, action_space, next_checkpoint
from rtaa.sim.state import WorldState
from rtaa.spec.mission import Mission

__all__ = ["PilotEnv", "PilotReward"]

_FAILURES = {"collision", "restricted entry"}
"""Failure causes charged `PilotReward.hazard` rather than `PilotReward.failure`."""


@dataclass(frozen=True)
class PilotReward:
    """The pilot's reward per decision: the sum of named terms (`PilotEnv.step`'s
    ``info["reward_terms"]``).

    - progress: `progress` × the fraction of the start-to-goal distance gained;
    - checkpoint: `checkpoint` per checkpoint newly visited;
    - success: `success` when the mission is completed;
    - failure: −`hazard` for a collision or a restricted entry, −`failure` for any
      other failure (missed checkpoint, deadline, order, budget, off-road);
    - fuel: −`fuel` × the fraction of the fuel budget burnt in the decision;
    - time: −`time` × the fraction of the time budget the decision took. With
      `time` = `progress`, a decision's progress and time terms sum to a gain
      exactly when the ego covers ground faster than the pace that reaches the
      goal on the budget (start-to-goal distance / time budget): the budget's
      pressure is felt at every decision, not only in the discounted failure
      at its end;
    - shaping: γ·Φ(s′) − Φ(s) (potential-based, so it leaves the optimal policy
      unchanged; Φ = 0 at the end of an episode), with
      Φ(s) = −`lane_shaping` · |lane − the next checkpoint's lane| / 3 · u
      − `restricted_shaping` · (1 − d/100 m)⁺, where u = (1 − its distance / 250 m)
      clipped into [0, 1] and d the distance to the restricted stretch ahead in
      the ego's lane.
    """

    progress: float = 2.0
    checkpoint: float = 0.5
    success: float = 2.0
    hazard: float = 2.0
    failure: float = 1.5
    fuel: float = 0.5
    time: float = 2.0
    lane_shaping: float = 1.0
    restricted_shaping: float = 1.0
    gamma: float = 0.95
    """Discount of the shaping potential (the learner's own γ)."""

    def potential(self, mission: Mission, state: WorldState) -> float:
        """Φ(state): how far the ego is from the lane the mission needs, and how close to a
        restricted stretch of its own lane."""
        phi = 0.0
        c = next_checkpoint(mission, state)
        if c is not None:
            urgency = min(max(1.0 - (c.start - state.x) / 250.0, 0.0), 1.0)
            phi -= self.lane_shaping * abs(state.lane - c.lane) / 3.0 * urgency
        ahead = math.inf
        for r in mission.restricted:
            if r.lanes[0] <= state.lane <= r.lanes[1] and r.end >= state.x:
                ahead = min(ahead, max(r.start - state.x, 0.0))
        phi -= self.restricted_shaping * max(1.0 - ahead / 100.0, 0.0)
        return phi


class PilotEnv(gymnasium.Env[np.ndarray, np.int64]):
    """The mission world for a learned pilot: pilot spaces, mission reward, randomized
    missions and traffic.

    `missions`: the layouts to draw from (uniformly); `traffic_scales`: multiples
    of each spec's vehicle count to draw from (uniformly).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012

    def __init__(
        self,
        missions: Sequence[Mission],
        *,
        traffic_scales: Sequence[float] = (1.0,),
        reward: PilotReward | None = None,
        neighbours: int = 8,
    ) -> None:
        if not missions:
            raise ConfigError("PilotEnv needs at least one mission")
        if not traffic_scales or min(traffic_scales) < 0:
            raise ConfigError(f"traffic scales must be ≥ 0, found {tuple(traffic_scales)}")
        self.missions = tuple(missions)
        self.traffic_scales = tuple(float(s) for s in traffic_scales)
        self.reward_terms = reward or PilotReward()
        self._observers = [PilotObservation(m, neighbours) for m in self.missions]
        self._worlds: dict[int, MissionEnv] = {}
        self.observation_space = self._observers[0].space()
        self.action_space = action_space()
        self._index = 0
        self._state: WorldState | None = None
        self._visited = 0
        self._progress = 0.0

    @property
    def mission(self) -> Mission:
        """The mission of the current episode."""
        return self.missions[self._index]

    @property
    def world(self) -> MissionEnv:
        """The `MissionEnv` of the current episode."""
        if self._index not in self._worlds:
            self._worlds[self._index] = MissionEnv(self.missions[self._index])
        return self._worlds[self._index]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a mission and a traffic scale, reset its world; the observation and ``info``
        (the world's, plus ``mission`` and ``vehicles``)."""
        super().reset(seed=seed)
        rng = self.np_random
        self._index = int(rng.integers(len(self.missions)))
        scale = self.traffic_scales[int(rng.integers(len(self.traffic_scales)))]
        vehicles = round(scale * self.mission.traffic.vehicles)
        world_seed = int(rng.integers(2**31 - 1))
        options = {"config": {"vehicles_count": vehicles}}
        _, info = self.world.reset(seed=world_seed, options=options)
        self._state = self.world.world_state()
        self._visited, self._progress = len(self._state.visited), info["progress"]
        info.update(mission=self.mission.name, vehicles=vehicles)
        return self._observers[self._index].encode(self._state), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold the command of `action` for one decision period; ``info["reward_terms"]``
        names the reward's terms."""
        before = self._state
        if before is None:
            raise RuntimeError("PilotEnv.step before reset")
        mission, rw = self.mission, self.reward_terms
        command = action_command(int(action), before, mission)
        _, _, terminated, truncated, info = self.world.step(command)
        after = self.world.world_state()
        self._state = after
        failed = terminated and not info["success"]
        visited = len(after.visited)
        fuel_budget, time_budget = mission.budget.fuel, mission.budget.time
        end = terminated or truncated
        phi_after = 0.0 if end else rw.potential(mission, after)
        terms = {
            "progress": rw.progress * (info["progress"] - self._progress),
            "checkpoint": rw.checkpoint * (visited - self._visited),
            "success": rw.success * float(info["success"]),
            "failure": -(rw.hazard if info["cause"] in _FAILURES else rw.failure) * failed,
            "fuel": -rw.fuel * (after.fuel - before.fuel) / fuel_budget if fuel_budget else 0.0,
            "time": -rw.time * (after.time - before.time) / time_budget if time_budget else 0.0,
            "shaping": rw.gamma * phi_after - rw.potential(mission, before),
        }
        self._visited, self._progress = visited, info["progress"]
        info["reward_terms"] = terms
        obs = self._observers[self._index].encode(after)
        return obs, float(sum(terms.values())), bool(terminated), bool(truncated), info

