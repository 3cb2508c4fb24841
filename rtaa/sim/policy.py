"""The spaces of a learned pilot: what a policy sees of the mission world, and what it may do.

A learned command source (the shipped DQN, a user's Stable-Baselines3 model)
sees a `WorldState` through `PilotObservation.encode` and answers with an index
into `PILOT_ACTIONS`, which `action_command` turns into the `Command` every other
planner emits. Both are mission-independent in shape, so one policy drives every
layout of the benchmark.

Observation: a float32 vector in [-1, 1] of `PilotObservation.size` = 7 + 5K + 16
entries (K = `neighbours`, 8 by default: 63 entries):

===================  ==========================================================
slice                fields (each clipped into [-1, 1])
===================  ==========================================================
``[0:7]``            ego: speed / 40 m/s; lateral offset from its lane's centre
                     / lane width; heading / (π/4); held target lane − lane;
                     a lane to the left exists (1/0); a lane to the right
                     exists (1/0); lane position 2·lane/(lanes − 1) − 1
``[7:7+5K]``         the K nearest other vehicles within 100 m ahead or behind,
                     nearest first (highway-env's kinematics): presence (1/0),
                     dx / 100 m, dy / (3 lane widths), dvx / 20 m/s,
                     dvy / 20 m/s, relative to the ego; absent rows are 0
``[7+5K:12+5K]``     next required checkpoint (the one the ``order`` awaits,
                     else the nearest unvisited one not yet passed): presence;
                     (its lane − lane) / 3; distance to its start / 200 m;
                     distance to its end / 200 m; time to its deadline / time
                     budget (1 without a deadline)
``[12+5K:14+5K]``    goal: distance to its start / road length; (nearest goal
                     lane − lane) / 3 (0 when any lane will do)
``[14+5K:16+5K]``    budget left: 1 − time / time budget; 1 − fuel / fuel budget
                     (1 when unbounded)
``[16+5K:23+5K]``    restricted regions ahead, per lane lane + d for d = −3 … 3:
                     distance to the start of the nearest restricted stretch of
                     that lane not yet passed / 200 m (0 inside it, 1 when none
                     is nearer than 200 m); −1 where lane + d is off the road
===================  ==========================================================

Action: ``Discrete(12)``, `PILOT_ACTIONS[a]` = (lane move, speed level): the
lane moves −1 (left), 0 (hold), +1 (right) relative to the held target lane,
clipped to the road and to one lane from the current lane (`executable_lane`);
the speed levels are 0.4, 0.6, 0.8 and 0.96 of the speed limit. Index
``a = 3·level + (move + 1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from rtaa.errors import ConfigError
from rtaa.model.command import Command, executable_lane
from rtaa.sim.state import WorldState
from rtaa.spec.mission import Checkpoint, Mission

__all__ = [
    "LANE_MOVES",
    "PILOT_ACTIONS",
    "SPEED_LEVELS",
    "PilotObservation",
    "action_command",
    "action_space",
    "next_checkpoint",
]

LANE_MOVES = (-1, 0, 1)
"""Lane moves relative to the held target lane: left, hold, right."""
SPEED_LEVELS = (0.4, 0.6, 0.8, 0.96)
"""Target speeds as fractions of the mission's speed limit."""
PILOT_ACTIONS: tuple[tuple[int, float], ...] = tuple(
    (move, level) for level in SPEED_LEVELS for move in LANE_MOVES
)
"""(lane move, speed level) of each discrete action, by index."""

EGO_FIELDS = (
    "speed", "lane_offset", "heading", "held_lane_change", "left_exists", "right_exists",
    "lane_position",
)  # fmt: skip
"""Names of the ego block's entries."""
VEHICLE_FIELDS = ("presence", "dx", "dy", "dvx", "dvy")
"""Names of each neighbour row's entries (highway-env's kinematics features)."""
MISSION_FIELDS = (
    "checkpoint_presence", "checkpoint_lane", "checkpoint_start", "checkpoint_end",
    "checkpoint_deadline", "goal_distance", "goal_lane", "time_left", "fuel_left",
)  # fmt: skip
"""Names of the mission block's entries (before the restricted block)."""
RESTRICTED_OFFSETS = (-3, -2, -1, 0, 1, 2, 3)
"""Lanes, relative to the ego's, whose restricted stretches ahead are observed."""

_SPEED_SCALE = 40.0  # m/s: highway-env's speed cap
_RANGE = 100.0  # m: vehicles farther ahead or behind are not observed
_REL_SPEED = 20.0  # m/s
_LOOKAHEAD = 200.0  # m: checkpoint and restricted distances saturate here
_HEADING = math.pi / 4
_LANE_SPAN = 3.0  # lanes


def action_space() -> spaces.Discrete:
    """The pilot's action space: one index per entry of `PILOT_ACTIONS`."""
    return spaces.Discrete(len(PILOT_ACTIONS))


def action_command(action: int, state: WorldState, mission: Mission) -> Command:
    """The `Command` of discrete `action` in `state`; ConfigError for an index out of range."""
    index = int(action)
    if not 0 <= index < len(PILOT_ACTIONS):
        raise ConfigError(f"a pilot action is 0 … {len(PILOT_ACTIONS) - 1}, found {action!r}")
    move, level = PILOT_ACTIONS[index]
    lanes = mission.road.lanes
    wanted = min(max(state.target_lane + move, 0), lanes - 1)
    lane = executable_lane(wanted, state.lane, lanes)
    return Command(lane, level * mission.road.speed_limit)


def next_checkpoint(mission: Mission, state: WorldState) -> Checkpoint | None:
    """The checkpoint the mission needs next: the one its ``order`` awaits, else the nearest
    unvisited one whose range is not behind the ego; None when none is left."""
    ahead = [c for c in mission.checkpoints if c.name not in state.visited and c.end >= state.x]
    rank = {name: i for i, name in enumerate(mission.order)}
    ahead.sort(key=lambda c: (rank.get(c.name, len(rank)), c.start))
    return ahead[0] if ahead else None


@dataclass(frozen=True)
class PilotObservation:
    """The pilot's observation of a mission world (layout in the module docstring)."""

    mission: Mission
    neighbours: int = 8
    """Other vehicles observed (the nearest ones)."""

    def __post_init__(self) -> None:
        if self.neighbours < 0:
            raise ConfigError(f"neighbours must be ≥ 0, found {self.neighbours}")

    @property
    def size(self) -> int:
        """Length of the observation vector."""
        return (
            len(EGO_FIELDS)
            + len(VEHICLE_FIELDS) * self.neighbours
            + len(MISSION_FIELDS)
            + len(RESTRICTED_OFFSETS)
        )

    def space(self) -> spaces.Box:
        """The observation space: a float32 Box in [-1, 1]."""
        return spaces.Box(low=-1.0, high=1.0, shape=(self.size,), dtype=np.float32)

    def encode(self, state: WorldState) -> np.ndarray:
        """The observation of `state` (a new float32 array)."""
        obs = np.concatenate(
            [self._ego(state), self._vehicles(state), self._mission(state),
             self._restricted(state)]
        )  # fmt: skip
        return np.clip(obs, -1.0, 1.0).astype(np.float32)

    # --- the blocks --------------------------------------------------------

    def _ego(self, s: WorldState) -> np.ndarray:
        road = self.mission.road
        top = road.lanes - 1
        offset = (s.y - s.lane * road.lane_width) / road.lane_width
        position = 2.0 * s.lane / top - 1.0 if top > 0 else 0.0
        heading = (s.heading + math.pi) % (2 * math.pi) - math.pi
        return np.array([
            s.speed / _SPEED_SCALE, offset, heading / _HEADING, s.target_lane - s.lane,
            float(s.lane > 0), float(s.lane < top), position,
        ])  # fmt: skip

    def _vehicles(self, s: WorldState) -> np.ndarray:
        rows = np.zeros((self.neighbours, len(VEHICLE_FIELDS)))
        o = s.others
        if len(o) and self.neighbours:
            dx, dy = o.x - s.x, o.y - s.y
            seen = np.flatnonzero(np.abs(dx) <= _RANGE)
            order = seen[np.argsort(np.hypot(dx[seen], dy[seen]), kind="stable")]
            nearest = order[: self.neighbours]
            n = nearest.size
            ego_vx, ego_vy = s.speed * math.cos(s.heading), s.speed * math.sin(s.heading)
            vy = o.speed[nearest] * np.sin(o.heading[nearest])
            rows[:n, 0] = 1.0
            rows[:n, 1] = dx[nearest] / _RANGE
            rows[:n, 2] = dy[nearest] / (_LANE_SPAN * self.mission.road.lane_width)
            rows[:n, 3] = (o.vx[nearest] - ego_vx) / _REL_SPEED
            rows[:n, 4] = (vy - ego_vy) / _REL_SPEED
        return rows.ravel()

    def _mission(self, s: WorldState) -> np.ndarray:
        m = self.mission
        time_budget, fuel_budget = m.budget.time, m.budget.fuel
        checkpoint = [0.0, 0.0, 1.0, 1.0, 1.0]
        c = next_checkpoint(m, s)
        if c is not None:
            deadline = 1.0
            if c.deadline is not None:
                deadline = (c.deadline - s.time) / (time_budget or c.deadline)
            checkpoint = [
                1.0, (c.lane - s.lane) / _LANE_SPAN, (c.start - s.x) / _LOOKAHEAD,
                (c.end - s.x) / _LOOKAHEAD, deadline,
            ]  # fmt: skip
        goal = m.goal
        goal_lane = 0.0
        if goal.lanes is not None:
            nearest = min(max(s.lane, goal.lanes[0]), goal.lanes[1])
            goal_lane = (nearest - s.lane) / _LANE_SPAN
        budget = [
            1.0 - s.time / time_budget if time_budget else 1.0,
            1.0 - s.fuel / fuel_budget if fuel_budget else 1.0,
        ]
        goal_block = [(goal.start - s.x) / m.road.length, goal_lane]
        return np.array(checkpoint + goal_block + budget)

    def _restricted(self, s: WorldState) -> np.ndarray:
        lanes = self.mission.road.lanes
        out = np.ones(len(RESTRICTED_OFFSETS))
        for i, d in enumerate(RESTRICTED_OFFSETS):
            lane = s.lane + d
            if not 0 <= lane < lanes:
                out[i] = -1.0
                continue
            for r in self.mission.restricted:
                if r.lanes[0] <= lane <= r.lanes[1] and r.end >= s.x:
                    out[i] = min(out[i], max(r.start - s.x, 0.0) / _LOOKAHEAD)
        return out
