"""`MissionEnv`: a highway-env world built from a `Mission`, with mission progress.

The ego is a highway-env `ControlledVehicle`: each action is a `Command`
whose lane and speed become the vehicle's `target_lane_index` and
`target_speed` for one decision period (`mission.monitor.step`), while
highway-env's own lane and speed controllers compute steering and
acceleration at every simulation frame. After every frame the mission
automaton is stepped with that frame's `Sample` and fuel is integrated, so a
checkpoint brushed between two decisions still counts and a restricted entry
ends the episode at the frame it happens.

Action: ``Box([0, 0], [lanes - 1, 40])`` = (target lane, target speed m/s);
the lane is rounded and both are clipped. A `Command` is accepted as is and
held for the period. A `CommandPlan` (what a planning fallback plans) is
executed as planned: its command j becomes the ego's target at frame
j · `frames_per_command` of the period (past its end the last one stays), each
through the same `CommandAction.act`, whose one-lane clamp (`executable_lane`)
is taken from the lane the period started in — as the monitor predicts it, so
a plan moves at most one lane per period, like a held command. A step runs one
period: the commands planned beyond it are not executed (the next decision
decides again, receding-horizon fashion).
Observation: see `rtaa.sim.observation`. Reward: progress towards the goal
(fraction of the start-to-goal distance gained) + 1 on success − 1 on failure.
``info``: the `MissionStatus` fields plus the command held, speed and crash flag.

One snapshot per decision: `decision_state` is the world at the current decision
instant, built once (the observation builds it after each step and reset) and
handed to every wrapper that reads the world at that instant — the planner, the
fault injector, the monitor shield, the viewer. Wrappers find the env with
`mission_env`, typed.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.action import ActionType
from highway_env.envs.common.observation import ObservationType
from highway_env.vehicle.controller import ControlledVehicle

from rtaa.errors import ConfigError, UnknownName
from rtaa.model.command import Command, CommandPlan, executable_lane
from rtaa.sim import world as _world
from rtaa.sim.observation import ObservationLayout
from rtaa.sim.progress import Cause, ProgressTracker
from rtaa.sim.render import MissionViewer
from rtaa.sim.state import OtherVehicles, WorldState
from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.formula import Sample
from rtaa.spec.mission import Mission

__all__ = ["MissionEnv", "mission_env"]

DEFAULT_NEIGHBOURS = 8
"""Other vehicles in the observation (the nearest ones)."""


class CommandAction(ActionType):
    """highway-env action type: (target lane, target speed), or a `Command`."""

    def __init__(self, env: MissionEnv) -> None:
        super().__init__(env)
        self.lanes = int(env.config["lanes_count"])

    def space(self) -> spaces.Box:
        """``[target_lane, target_speed]`` in ``[0, lanes − 1] × [0, 40 m/s]``."""
        low = np.array([0.0, 0.0], dtype=np.float32)
        high = np.array([self.lanes - 1, _world.SPEED_CAP], dtype=np.float32)
        return spaces.Box(low=low, high=high, dtype=np.float32)

    @property
    def vehicle_class(self) -> type[ControlledVehicle]:
        """The ego's class."""
        return ControlledVehicle

    def to_command(self, action: Command | np.ndarray) -> Command:
        """The `Command` an action stands for; lane rounded, both clipped to the space.

        Raises ValueError for a non-finite lane or speed: there is no command to hold.
        """
        if isinstance(action, Command):
            lane, speed = float(action.target_lane), float(action.target_speed)
        else:
            lane, speed = (float(v) for v in np.asarray(action, dtype=float).reshape(2))
        if not (np.isfinite(lane) and np.isfinite(speed)):
            raise ConfigError(f"command must be finite, found lane={lane}, speed={speed}")
        lane_index = int(np.clip(round(lane), 0, self.lanes - 1))
        return Command(lane_index, float(np.clip(speed, 0.0, _world.SPEED_CAP)))

    def act(self, action: Command | np.ndarray, period_lane: int | None = None) -> None:
        """Hold the command: set the ego's target lane (at most one lane from
        `period_lane`, the lane the decision period started in, by default the
        ego's lane now; `executable_lane`) and speed."""
        command = self.to_command(action)
        ego = self.controlled_vehicle
        current = int(ego.lane_index[2]) if period_lane is None else period_lane
        lane = executable_lane(command.target_lane, current, self.lanes)
        ego.target_lane_index = (*_world.ROAD_NODES, lane)
        ego.target_speed = command.target_speed


class MissionObservation(ObservationType):
    """highway-env observation type: `ObservationLayout.encode` of `MissionEnv.world_state`."""

    def __init__(self, env: MissionEnv, layout: ObservationLayout) -> None:
        super().__init__(env)
        self.layout = layout

    def space(self) -> spaces.Box:
        """The layout's Box."""
        return self.layout.space()

    def observe(self) -> np.ndarray:
        """The current observation."""
        return self.layout.encode(self.env.decision_state())


class MissionEnv(AbstractEnv):
    """A gymnasium env for one mission; registered as ``rtaa/Mission-v0``.

    Give either `mission` (a compiled `Mission`) or `spec` (a ``.mission``
    path). `seed` resets the env with that seed right away. `config` overrides
    keys of the highway-env config built by `rtaa.sim.world.highway_config`.
    """

    # Not a ClassVar, as in gymnasium.Env: highway-env writes render_fps into it, so
    # each instance gets its own copy.
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 2}  # noqa: RUF012
    viewer: MissionViewer | None
    action_type: CommandAction

    def __init__(
        self,
        mission: Mission | None = None,
        spec: str | Path | None = None,
        *,
        seed: int | None = None,
        render_mode: str | None = None,
        neighbours: int = DEFAULT_NEIGHBOURS,
        config: dict[str, Any] | None = None,
    ) -> None:
        if mission is None:
            if spec is None:
                raise TypeError("MissionEnv needs one of mission= or spec=")
            from rtaa.spec.compile import load_mission  # the compiler is only needed for paths

            mission = load_mission(spec)
        elif spec is not None:
            raise TypeError("MissionEnv takes mission= or spec=, not both")
        self.mission = mission
        self.neighbours = neighbours
        # highway-env writes render_fps into `metadata`; keep that per instance.
        self.metadata = dict(type(self).metadata)
        self._tracker = ProgressTracker(mission)
        self._decisions = 0
        self.frame_states: list[WorldState] | None = None
        """When a list, every frame of each decision period appends its `world_state`
        here (cleared at each period's start; the oracle reads S_p at every frame)."""
        self._last_progress = 0.0
        self._decision_state: WorldState | None = None
        base = _world.highway_config(mission)
        base.update(config or {})
        super().__init__(config=base, render_mode=render_mode)
        if seed is not None:
            self.reset(seed=seed)

    # --- configuration and spaces ------------------------------------------

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Every accepted config key; `highway_config` fills them from a mission."""
        config = super().default_config()
        del config["observation"], config["action"]
        config.update(
            {
                "screen_width": 600,
                "screen_height": 150,
                "centering_position": [0.3, 0.5],
                "frames_per_decision": 15,
                "duration": 60.0,
                "lanes_count": 4,
                "lane_width": 4.0,
                "road_length": 1000.0,
                "speed_limit": 30.0,
                "vehicles_count": 0,
                "vehicles_density": 1.0,
                "initial_lane_id": 0,
                "initial_position": 0.0,
                "initial_speed": 25.0,
            }
        )
        return config

    def configure(self, config: dict[str, Any] | None) -> None:
        """Update the config; an unknown key is an error, not silently ignored."""
        unknown = sorted(set(config or {}) - set(self.default_config()))
        if unknown:
            raise UnknownName("MissionEnv config key", unknown[0], sorted(self.default_config()),
                              "known")  # fmt: skip
        super().configure(config)

    def define_spaces(self) -> None:
        """Command action Box and the mission observation Box."""
        layout = ObservationLayout.for_mission(
            self.mission, self.neighbours, float(self.config["duration"])
        )
        self.action_type = CommandAction(self)
        self.observation_type = MissionObservation(self, layout)
        self.action_space = self.action_type.space()
        self.observation_space = self.observation_type.space()

    # --- the scene -----------------------------------------------------------

    def _reset(self) -> None:
        self._decision_state = None
        self.road = _world.build_road(self.config, self.np_random)
        self.vehicle = _world.place_ego(self.road, self.config)
        _world.spawn_traffic(self.road, self.config)
        self._decisions = 0
        self._tracker.reset()
        self._tracker.advance(self._frame_sample(), crashed=False, on_road=self.vehicle.on_road)
        self._last_progress = self._tracker.status().progress

    # --- the frame loop ------------------------------------------------------

    def _simulate(self, action: Command | CommandPlan | np.ndarray | None = None) -> None:
        """Hold the command (or execute the plan) for one decision period, tracking the
        mission every frame."""
        if self._tracker.cause is not None:
            return  # the episode is over; nothing moves any more
        self._decision_state = None  # the world moves (the targets first)
        action_type = self.action_type
        plan: CommandPlan | None = None
        if isinstance(action, CommandPlan):
            plan = action
            for command in plan.commands:  # a non-finite command raises before anything moves
                action_type.to_command(command)
        elif action is not None:
            action_type.act(action)
        dt = 1.0 / self.config["simulation_frequency"]
        ego = self.vehicle
        period_lane = int(ego.lane_index[2])
        if self.frame_states is not None:
            self.frame_states.clear()
        for frame in range(int(self.config["frames_per_decision"])):
            if plan is not None and frame % plan.frames_per_command == 0:
                index = frame // plan.frames_per_command
                if index < len(plan.commands):
                    action_type.act(plan.commands[index], period_lane)
            speed = ego.speed
            self.road.act()
            self.road.step(dt)
            self.steps += 1
            # clip_actions() has written the applied acceleration back into the action.
            self._tracker.burn(speed, ego.action["acceleration"], dt)
            cause = self._tracker.advance(
                self._frame_sample(), crashed=ego.crashed, on_road=ego.on_road
            )
            if self.frame_states is not None:
                self.frame_states.append(self.world_state())
            if cause is not None:
                break
        self._decisions += 1
        if self._tracker.cause is None and self._decisions >= _world.max_decisions(self.config):
            self._tracker.truncate(Cause.STEP_LIMIT)

    def _frame_sample(self) -> Sample:
        ego = self.vehicle
        others = [v for v in self.road.vehicles if v is not ego]
        ox = np.array([v.position[0] for v in others])
        oy = np.array([v.position[1] for v in others])
        ov = np.array([v.velocity[0] for v in others])
        lane = int(ego.lane_index[2])
        state = (float(ego.position[0]), float(ego.position[1]), float(ego.speed), lane)
        return self._tracker.sample_at(state, int(ego.target_lane_index[2]), (ox, oy, ov))

    # --- gymnasium's template pieces ----------------------------------------

    def _rewards(self, action: Any) -> dict[str, float]:
        progress = self._tracker.status().progress
        cause = self._tracker.cause
        failed = cause is not None and cause is not Cause.SUCCESS and not cause.is_truncation
        terms = {
            "progress": progress - self._last_progress,
            "success": float(cause is Cause.SUCCESS),
            "failure": float(failed),
        }
        self._last_progress = progress
        return terms

    def _reward(self, action: Any) -> float:
        terms = self._rewards(action)
        return float(terms["progress"] + terms["success"] - terms["failure"])

    def _is_terminated(self) -> bool:
        cause = self._tracker.cause
        return cause is not None and not cause.is_truncation

    def _is_truncated(self) -> bool:
        cause = self._tracker.cause
        return cause is not None and cause.is_truncation

    def _info(self, obs: np.ndarray, action: Any = None) -> dict[str, Any]:
        info = self._tracker.status().to_info()
        ego = self.vehicle
        info["command"] = (int(ego.target_lane_index[2]), float(ego.target_speed))
        info["speed"] = float(ego.speed)
        info["crashed"] = bool(ego.crashed)
        return info

    # --- for monitors, oracles and viewers -----------------------------------

    def decision_state(self) -> WorldState:
        """The world at the current decision instant: `world_state`, built once per
        instant (a step or a reset makes the next one) and shared by every reader of
        the instant (observation, planner, fault injector, monitor shield, viewer)."""
        if self._decision_state is None:
            self._decision_state = self.world_state()
        return self._decision_state

    def world_state(self) -> WorldState:
        """The current world as plain numbers and arrays (see `rtaa.sim.state`), built
        now: for a world changed by hand (a test placing a vehicle) or between two
        decisions (`frame_states`); a decision's readers take `decision_state`."""
        ego = self.vehicle
        rows = [
            (
                float(v.position[0]),
                float(v.position[1]),
                float(v.velocity[0]),
                float(v.speed),
                float(v.heading),
                int(v.lane_index[2]),
            )
            for v in self.road.vehicles
            if v is not ego
        ]
        tracker = self._tracker
        automaton = tracker.automaton
        return WorldState(
            time=tracker.time,
            fuel=tracker.fuel,
            x=float(ego.position[0]),
            y=float(ego.position[1]),
            heading=float(ego.heading),
            speed=float(ego.speed),
            lane=int(ego.lane_index[2]),
            target_lane=int(ego.target_lane_index[2]),
            target_speed=float(ego.target_speed),
            others=OtherVehicles.from_rows(rows),
            visited=frozenset(automaton.visited(tracker.state)),
            goal_reached=bool(automaton.goal_reached(tracker.state)),
            mission_state=tracker.state,
        )

    @property
    def automaton(self) -> MissionAutomaton:
        """The mission automaton tracking this env's progress (``world_state().mission_state``
        is its state)."""
        return self._tracker.automaton

    def clone(self) -> MissionEnv:
        """An independent copy that continues exactly as this env would (no viewer)."""
        return copy.deepcopy(self)

    def render(self) -> np.ndarray | None:
        """An RGB array of highway-env's view with the mission drawn over it."""
        if self.render_mode is None:
            return None
        if self.viewer is None:
            self.viewer = MissionViewer(self)
        self.viewer.display()
        return self.viewer.get_image()


def mission_env(env: gymnasium.Env[Any, Any]) -> MissionEnv:
    """The `MissionEnv` under `env`'s wrappers (a wrapper's world, typed).

    Raises TypeError when `env` does not wrap a `MissionEnv`.
    """
    world = env.unwrapped
    if not isinstance(world, MissionEnv):
        raise TypeError(f"expected an env wrapping a MissionEnv, found {type(world).__name__}")
    return world
