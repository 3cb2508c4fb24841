"""A plain numpy twin of the vehicle model: the benchmark baseline and the tests' cross-check.

Written independently of the CasADi expressions, straight from highway-env
1.12's `ControlledVehicle.act` / `Vehicle.clip_actions` / `Vehicle.step` and the
documented fuel model, vectorised over a leading axis of candidates: states
have shape (N, 5), commands (N, 2).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from rtaa.model.lanes import NUMPY, executable_lane, lane_of
from rtaa.model.vehicle import ModelConfig

__all__ = ["reference_frame", "reference_step", "reference_successors"]

Array = npt.NDArray[np.float64]


def _not_zero(value: Array, eps: float) -> Array:
    return np.where(np.abs(value) > eps, value, np.where(value >= 0, eps, -eps))


def _wrap_to_pi(angle: Array) -> Array:
    return ((angle + np.pi) % (2 * np.pi)) - np.pi


def reference_frame(
    state: npt.ArrayLike, command: npt.ArrayLike, config: ModelConfig
) -> tuple[Array, Array]:
    """One frame: (next states (N, 5), controls (N, 2) = acceleration, steering)."""
    s = np.atleast_2d(np.asarray(state, dtype=float))
    c = np.atleast_2d(np.asarray(command, dtype=float))
    x, y, heading, speed, fuel = s.T
    gains, car, dt = config.gains, config.bicycle, config.frame_dt
    # steering_control on a straight lane: lateral error to the target lane's centre.
    lateral = y - c[:, 0] * config.lane_width
    divisor = _not_zero(speed, gains.speed_floor)
    heading_command = np.arcsin(np.clip(-(1 / gains.tau_lateral) * lateral / divisor, -1, 1))
    heading_ref = 0.0 + np.clip(heading_command, -np.pi / 4, np.pi / 4)
    heading_rate = (1 / gains.tau_heading) * _wrap_to_pi(heading_ref - heading)
    slip = np.arcsin(np.clip(car.length / 2 / divisor * heading_rate, -1, 1))
    steering = np.clip(np.arctan(2 * np.tan(slip)), -gains.max_steering, gains.max_steering)
    # speed_control, then clip_actions' speed limiting.
    acceleration = (1 / gains.tau_acc) * (c[:, 1] - speed)
    acceleration = np.where(
        speed > car.max_speed,
        np.minimum(acceleration, car.max_speed - speed),
        np.where(
            speed < car.min_speed, np.maximum(acceleration, car.min_speed - speed), acceleration
        ),
    )
    # Vehicle.step: explicit Euler with the start-of-frame speed and heading.
    beta = np.arctan(1 / 2 * np.tan(steering))
    rate = 0.0 if config.fuel is None else config.fuel.rate(speed, acceleration, np.maximum)
    after = np.stack(
        [
            x + speed * np.cos(heading + beta) * dt,
            y + speed * np.sin(heading + beta) * dt,
            heading + speed * np.sin(beta) / (car.length / 2) * dt,
            speed + acceleration * dt,
            fuel + rate * dt,
        ],
        axis=1,
    )
    return after, np.stack([acceleration, steering], axis=1)


def reference_step(state: npt.ArrayLike, command: npt.ArrayLike, config: ModelConfig) -> Array:
    """One decision period (`config.frames_per_step` frames) under held commands, (N, 5)."""
    after = np.atleast_2d(np.asarray(state, dtype=float))
    held = np.array(np.atleast_2d(np.asarray(command, dtype=float)))
    if config.lanes is not None:
        current = lane_of(after[:, 1], config.lane_width, config.lanes, NUMPY)
        held[:, 0] = executable_lane(held[:, 0], current, config.lanes, NUMPY)
    for _ in range(config.frames_per_step):
        after, _controls = reference_frame(after, held, config)
    return after


def reference_successors(
    state: npt.ArrayLike, command: npt.ArrayLike, horizon: int, config: ModelConfig
) -> Array:
    """Successors of holding each command for `horizon` periods, shape (N, H, 5)."""
    successors = []
    after = np.atleast_2d(np.asarray(state, dtype=float))
    for _ in range(horizon):
        after = reference_step(after, command, config)
        successors.append(after)
    return np.stack(successors, axis=1)
