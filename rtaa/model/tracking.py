"""The tracking law: how the ego turns a `Command` into acceleration and steering.

This is highway-env 1.12's `ControlledVehicle.steering_control` and
`speed_control` specialised to rtaa's straight road (lane ``i`` centred at
``y = i * lane_width``, every lane heading 0 along +x):

1. lateral error to the *target* lane's centre → lateral speed command
   ``-e_y / tau_lateral``;
2. lateral speed → heading reference ``arcsin(clip(v_lat / v, -1, 1))``,
   clipped to ±π/4 (the lane's own future heading is 0 on a straight road, so
   highway-env's pursuit look-ahead, `TAU_PURSUIT`, has no effect);
3. heading error (wrapped to [-π, π)) → heading-rate command ``/ tau_heading``;
4. heading rate → slip angle ``arcsin(clip(L/2 · rate / v, -1, 1))`` → steering
   ``arctan(2 tan(slip))``, clipped to ±`max_steering`;
5. speed error → acceleration ``/ tau_acc`` (the bicycle then limits it).

Divisions by the speed use highway-env's `not_zero` (|v| ≥ 0.01 m/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from rtaa.model.bicycle import HEADING, SPEED, Y

__all__ = ["TrackingGains", "tracking_controls", "wrap_to_pi"]


@dataclass(frozen=True)
class TrackingGains:
    """Time constants of highway-env's `ControlledVehicle` controllers."""

    tau_acc: float = 0.6
    """Speed-tracking time constant, s (`TAU_ACC`)."""
    tau_heading: float = 0.2
    """Heading-tracking time constant, s (`TAU_HEADING`)."""
    tau_lateral: float = 0.6
    """Lateral-position time constant, s (`TAU_LATERAL`)."""
    max_steering: float = math.pi / 3
    """Largest steering angle, rad (`MAX_STEERING_ANGLE`)."""
    speed_floor: float = 1e-2
    """Smallest |speed| divided by, m/s (`utils.not_zero`'s eps)."""

    def __post_init__(self) -> None:
        for name in ("tau_acc", "tau_heading", "tau_lateral", "max_steering", "speed_floor"):
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"tracking gain {name} must be positive, found {value}")


def wrap_to_pi(angle: ca.SX) -> ca.SX:
    """Angle wrapped to [-π, π), as highway-env's ``((a + π) mod 2π) - π`` (floored mod)."""
    shifted = angle + math.pi
    return shifted - 2 * math.pi * ca.floor(shifted / (2 * math.pi)) - math.pi


def _clip(value: ca.SX, low: float, high: float) -> ca.SX:
    # numpy's clip is min(max(value, low), high); keep that order.
    return ca.fmin(ca.fmax(value, low), high)


def _not_zero(value: ca.SX, eps: float) -> ca.SX:
    return ca.if_else(ca.fabs(value) > eps, value, ca.if_else(value >= 0, eps, -eps))


def tracking_controls(
    state: ca.SX,
    target_y: ca.SX,
    target_speed: ca.SX,
    gains: TrackingGains,
    length: float,
) -> tuple[ca.SX, ca.SX]:
    """(acceleration, steering) that highway-env's controllers command at `state`.

    `target_y` is the target lane's centre line, m; `length` the vehicle
    length, m (the bicycle's wheelbase is half of it). The acceleration is the
    raw command, before the bicycle's speed limiting.
    """
    speed = _not_zero(state[SPEED], gains.speed_floor)
    lateral_speed_command = -(1 / gains.tau_lateral) * (state[Y] - target_y)
    heading_command = ca.asin(_clip(lateral_speed_command / speed, -1, 1))
    heading_ref = 0.0 + _clip(heading_command, -math.pi / 4, math.pi / 4)
    heading_rate_command = (1 / gains.tau_heading) * wrap_to_pi(heading_ref - state[HEADING])
    slip_angle = ca.asin(_clip(length / 2 / speed * heading_rate_command, -1, 1))
    steering = _clip(ca.atan(2 * ca.tan(slip_angle)), -gains.max_steering, gains.max_steering)
    acceleration = (1 / gains.tau_acc) * (target_speed - state[SPEED])
    return acceleration, steering
