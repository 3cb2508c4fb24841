"""`VehicleModel`: the one CasADi definition the monitor and the fallback predict with.

The world holds a `Command` over a decision period of `frames_per_step`
simulation frames; at every frame the tracking law computes controls from the
current state and the bicycle integrates them for `frame_dt` (highway-env's
``1 / simulation_frequency``). The model state is (x, y, heading, speed, fuel
used); a command is the vector (target_lane, target_speed).

All `casadi.Function`s are named and built once: `frame`, `bicycle` and `step`
when the model is constructed, `rollout(H)` and `successors(H, N)` on first
request, then cached. The configuration is a frozen dataclass, so nothing can
change after construction. For the hot path see `rtaa.model.predictor`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from rtaa.errors import ConfigError
from rtaa.model.bicycle import (
    ACCELERATION,
    FUEL,
    SPEED,
    STATE_SIZE,
    STEERING,
    BicycleParams,
    Y,
    bicycle_step,
    bicycle_step_at_slip,
    limit_acceleration,
)
from rtaa.model.codegen import compile_function
from rtaa.model.fuel import FuelModel
from rtaa.model.lanes import CASADI, executable_lane, lane_of
from rtaa.model.tracking import TrackingGains, tracking_controls

__all__ = ["COMMAND_SIZE", "ModelConfig", "VehicleModel", "frames_per_period"]

COMMAND_SIZE = 2
"""A command vector is (target_lane, target_speed)."""

def frames_per_period(simulation_frequency: float, decision_period: float) -> int:
    """Frames per decision period: frequency × period, which must be a whole number ≥ 1.

    The world holds commands for exactly this many frames (`rtaa.sim.world`
    calls this function): a period that is not a whole number of frames would be
    held for a duration that drifts from the one predicted.
    """
    exact = simulation_frequency * decision_period
    frames = round(exact)
    if frames < 1 or abs(frames - exact) > 1e-6:
        raise ConfigError(
            f"decision period {decision_period} s is not a whole number (≥ 1) of frames "
            f"at {simulation_frequency} Hz"
        )
    return frames


@dataclass(frozen=True)
class ModelConfig:
    """Everything the vehicle model depends on, in SI units."""

    frame_dt: float = 1 / 15
    """Simulation frame, s (highway-env's 1 / simulation_frequency)."""
    frames_per_step: int = 15
    """Frames per decision period (see `frames_per_period`)."""
    lane_width: float = 4.0
    """Lane width, m; lane i is centred at y = i · lane_width."""
    bicycle: BicycleParams = field(default_factory=BicycleParams)
    """Vehicle length and speed limits."""
    gains: TrackingGains = field(default_factory=TrackingGains)
    """Time constants of the tracking law."""
    fuel: FuelModel | None = None
    """Fuel model constants (a mission's, `FuelModel.of(mission.vehicle)`); None: no
    fuel model, the fuel state is held."""
    lanes: int | None = None
    """Lanes of the road. When set, each decision period first limits the command's
    lane as the world does (`rtaa.model.lanes.executable_lane`: at most one lane
    from the lane the period starts in); None: the command's lane as given, as a
    bare highway-env `ControlledVehicle` takes it."""

    def __post_init__(self) -> None:
        if not self.frame_dt > 0:
            raise ConfigError(f"frame duration must be positive, found {self.frame_dt} s")
        if self.frames_per_step < 1:
            raise ConfigError(f"frames per step must be ≥ 1, found {self.frames_per_step}")
        if not self.lane_width > 0:
            raise ConfigError(f"lane width must be positive, found {self.lane_width} m")
        if self.lanes is not None and self.lanes < 1:
            raise ConfigError(f"a road has at least one lane, found {self.lanes}")

    @classmethod
    def from_simulation(
        cls, simulation_frequency: float, decision_period: float, **fields: object
    ) -> ModelConfig:
        """Config for a world at `simulation_frequency` Hz deciding every `decision_period` s.

        Other fields (lane_width, bicycle, gains, fuel) pass through.
        """
        return cls(
            frame_dt=1 / simulation_frequency,
            frames_per_step=frames_per_period(simulation_frequency, decision_period),
            **fields,  # type: ignore[arg-type]
        )

    @property
    def step_duration(self) -> float:
        """Length of one decision period, s."""
        return self.frame_dt * self.frames_per_step


class VehicleModel:
    """Named CasADi Functions for the ego's frames, decision steps and successor rollouts."""

    def __init__(self, config: ModelConfig | None = None) -> None:
        self.config = config or ModelConfig()
        self.bicycle = self._build_bicycle()
        """bicycle:(state[5], controls[2]) → (next[5]): one frame under given controls."""
        self.frame = self._build_frame()
        """frame:(state[5], command[2]) → (next[5], controls[2]): tracking law + one frame."""
        self.step = self._build_step()
        """step:(state[5], command[2]) → (next[5]): one decision period (frames unrolled)."""
        self._rollouts: dict[int, ca.Function] = {}
        self._frame_rollouts: dict[int, ca.Function] = {}
        self._successors: dict[tuple[int, int, bool], ca.Function] = {}

    def _build_bicycle(self) -> ca.Function:
        cfg = self.config
        state = ca.SX.sym("state", STATE_SIZE)
        controls = ca.SX.sym("controls", 2)
        acceleration = limit_acceleration(state[SPEED], controls[ACCELERATION], cfg.bicycle)
        pose = bicycle_step(state, acceleration, controls[STEERING], cfg.frame_dt, cfg.bicycle)
        return ca.Function(
            "bicycle", [state, controls], [self._with_fuel(state, pose, acceleration)],
            ["state", "controls"], ["next"],
        )

    def _build_frame(self) -> ca.Function:
        cfg = self.config
        state = ca.SX.sym("state", STATE_SIZE)
        command = ca.SX.sym("command", COMMAND_SIZE)
        target_y = command[0] * cfg.lane_width
        tracked = tracking_controls(state, target_y, command[1], cfg.gains, cfg.bicycle.length)
        applied = limit_acceleration(state[SPEED], tracked.acceleration, cfg.bicycle)
        # The bicycle's slip angle under the steering comes from the commanded slip
        # directly (rtaa.model.tracking), so `next` does not go through the steering.
        pose = bicycle_step_at_slip(state, applied, tracked.slip_sine, cfg.frame_dt, cfg.bicycle)
        return ca.Function(
            "frame", [state, command],
            [self._with_fuel(state, pose, applied), ca.vertcat(applied, tracked.steering)],
            ["state", "command"], ["next", "controls"],
        )

    def _with_fuel(self, state: ca.SX, pose: ca.SX, acceleration: ca.SX) -> ca.SX:
        """The next model state: `pose` and the fuel used over the frame.

        The fuel rate sees the acceleration actually applied, after limiting.
        """
        cfg = self.config
        fuel = state[FUEL]
        if cfg.fuel is not None:
            fuel = fuel + cfg.fuel.rate(state[SPEED], acceleration) * cfg.frame_dt
        return ca.vertcat(pose, fuel)

    def _build_step(self) -> ca.Function:
        state = ca.SX.sym("state", STATE_SIZE)
        command = ca.SX.sym("command", COMMAND_SIZE)
        # Calling an SX Function on SX symbols inlines it: the step is one flat
        # expression graph, cheaper to evaluate than a loop node.
        held = ca.vertcat(self._executable_lane(state, command[0]), command[1])
        after = state
        for _ in range(self.config.frames_per_step):
            after = self.frame(after, held)[0]
        return ca.Function("step", [state, command], [after], ["state", "command"], ["next"])

    def _executable_lane(self, state: ca.SX, lane: ca.SX) -> ca.SX:
        """`executable_lane` in CasADi: the lane this period drives toward."""
        cfg = self.config
        if cfg.lanes is None:
            return lane
        current = lane_of(state[Y], cfg.lane_width, cfg.lanes, CASADI)
        return executable_lane(lane, current, cfg.lanes, CASADI)

    def rollout(self, horizon: int) -> ca.Function:
        """rollout_H:(state[5], commands[2×H]) → (successors[5×H]): command k held in period k.

        Column k of `successors` is the state at the end of decision period k+1.
        """
        _check_positive("horizon", horizon)
        if horizon not in self._rollouts:
            accumulated = self.step.mapaccum(f"rollout_{horizon}", horizon)
            self._rollouts[horizon] = accumulated
        return self._rollouts[horizon]

    def frame_rollout(self, frames: int) -> ca.Function:
        """frames_n:(state[5], commands[2×n]) → (states[5×n]): command f held at frame f.

        Column f of `states` is the state after frame f + 1. No lane clamp is applied:
        the commands are taken as the world's `CommandAction.act` hands them to the
        ego (a plan whose lanes stay within one lane of the ego's, as the MPC
        fallback's do, is clamped by nothing).
        """
        _check_positive("frames", frames)
        if frames not in self._frame_rollouts:
            self._frame_rollouts[frames] = self.frame.mapaccum(f"frames_{frames}", frames)
        return self._frame_rollouts[frames]

    def successors(self, horizon: int, candidates: int = 1, jit: bool = False) -> ca.Function:
        """Successors of holding each candidate command for `horizon` periods.

        successors_H_N:(state[5], commands[2×N]) → (successors[5×(H·N)]): columns
        n·H .. n·H+H-1 are the successors x̂_{t+1..t+H} of candidate n. With
        `jit`, the function is compiled with the system C compiler (``cc`` on
        PATH; about a second, once: the library is cached, `rtaa.model.codegen`).
        """
        _check_positive("horizon", horizon)
        _check_positive("candidates", candidates)
        key = (horizon, candidates, jit)
        if key not in self._successors:
            held = self._held(horizon, jit)
            if candidates > 1:
                # Map over the commands only; the state (input 0) is shared.
                held = held.map(f"{held.name()}_{candidates}", "serial", candidates, [0], [], {})
            self._successors[key] = held
        return self._successors[key]

    def _held(self, horizon: int, jit: bool) -> ca.Function:
        state = ca.SX.sym("state", STATE_SIZE)
        command = ca.SX.sym("command", COMMAND_SIZE)
        columns = []
        after = state
        for _ in range(horizon):
            after = self.step(after, command)
            columns.append(after)
        held = ca.Function(
            f"successors_{horizon}", [state, command], [ca.horzcat(*columns)],
            ["state", "command"], ["successors"],
        )
        # Compiled with the system C compiler (and cached on disk), the prediction
        # is about 3x faster than on CasADi's SX virtual machine (bench/model_eval.py).
        return compile_function(held) if jit else held


def _check_positive(name: str, value: int) -> None:
    if value < 1:
        raise ConfigError(f"{name} must be ≥ 1, found {value}")
