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
4. heading rate → slip angle ``s = arcsin(z)``, ``z = clip(L/2 · rate / v, -1, 1)``
   → steering ``arctan(2 tan(s))``, clipped to ±`max_steering`;
5. speed error → acceleration ``/ tau_acc`` (the bicycle then limits it).

Divisions by the speed use highway-env's `not_zero` (|v| ≥ 0.01 m/s).

The bicycle turns the steering δ back into its slip angle β = arctan(tan(δ)/2)
(`rtaa.model.bicycle`); composed, the two are a clip of the commanded slip.
β(δ) is increasing on (-π/2, π/2), where δ = arctan(2 tan s) lies, and
β(arctan(2 tan s)) = s; so clipping δ to ±`max_steering` clips β to
±β_max = ±β(max_steering): β = clip(s, ±β_max). sin is increasing on
[-π/2, π/2], hence sin β = clip(z, ±sin β_max). At |z| = 1 (s = ±π/2, where
tan s is ~1.6e16 in floating point) both forms give ±sin β_max. When
`max_steering` ≥ π/2 the clip never acts, β = s and the bound is 1. The
frame's next state uses sin β in this form (`TrackingControls.slip_sine`),
which skips the chain's second arcsin, its tan and its two arctan; the
steering itself is still computed, for reporting, as highway-env does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca

from rtaa.errors import ConfigError
from rtaa.model.bicycle import HEADING, SPEED, Y

__all__ = ["TrackingControls", "TrackingGains", "tracking_controls", "wrap_to_pi"]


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
                raise ConfigError(f"tracking gain {name} must be positive, found {value}")

    @property
    def max_slip_sine(self) -> float:
        """sin β_max: the sine of the bicycle's slip angle at full steering.

        sin(arctan(tan(max_steering) / 2)), the bicycle's own operations on the
        clipped steering; 1 when max_steering ≥ π/2 (the steering never saturates).
        """
        if self.max_steering >= math.pi / 2:
            return 1.0
        return math.sin(math.atan(math.tan(self.max_steering) / 2))


class TrackingControls(NamedTuple):
    """What the tracking law commands at one state, as CasADi expressions."""

    acceleration: ca.SX
    """Speed-tracking acceleration, m/s², before the bicycle's speed limiting."""
    steering: ca.SX
    """Steering angle δ, rad, as highway-env reports it."""
    slip_sine: ca.SX
    """sin β of the bicycle's slip angle β = arctan(tan(δ)/2) under that steering,
    computed from the commanded slip without the steering (see the module docstring)."""


def wrap_to_pi(angle: ca.SX) -> ca.SX:
    """Angle wrapped to [-π, π), as highway-env's ``((a + π) mod 2π) - π`` (floored mod)."""
    shifted = angle + math.pi
    return shifted - 2 * math.pi * ca.floor(shifted / (2 * math.pi)) - math.pi


def _clip(value: ca.SX, low: float, high: float) -> ca.SX:
    # numpy's clip is min(max(value, low), high); keep that order.
    return ca.fmin(ca.fmax(value, low), high)


def _not_zero(value: ca.SX, eps: float) -> ca.SX:
    return ca.if_else(ca.fabs(value) > eps, value, ca.if_else(value >= 0, eps, -eps))


_HEADING_SINE = math.nextafter(math.sin(math.pi / 4), 1.0)
"""The smallest double whose arcsin is ≥ π/4. highway-env clips arcsin(clip(u, ±1))
to ±π/4; clipping u to ±this first gives the same value for every u (arcsin is
monotone), and keeps the derivative finite where highway-env's inner clip binds
(arcsin' is infinite at ±1, and 0 · inf is NaN), which an optimal-control
fallback differentiating this law needs."""


def _slip_command_sine(
    state: ca.SX, target_y: ca.SX, gains: TrackingGains, length: float
) -> ca.SX:
    """z = sin s of the slip angle s the steering law commands (steps 1–4), in [-1, 1]."""
    speed = _not_zero(state[SPEED], gains.speed_floor)
    lateral_speed_command = -(1 / gains.tau_lateral) * (state[Y] - target_y)
    heading_command = ca.asin(_clip(lateral_speed_command / speed, -_HEADING_SINE, _HEADING_SINE))
    heading_ref = 0.0 + _clip(heading_command, -math.pi / 4, math.pi / 4)
    heading_rate_command = (1 / gains.tau_heading) * wrap_to_pi(heading_ref - state[HEADING])
    return _clip(length / 2 / speed * heading_rate_command, -1, 1)


def tracking_controls(
    state: ca.SX,
    target_y: ca.SX,
    target_speed: ca.SX,
    gains: TrackingGains,
    length: float,
) -> TrackingControls:
    """The controls highway-env's controllers command at `state`.

    `target_y` is the target lane's centre line, m; `length` the vehicle
    length, m (the bicycle's wheelbase is half of it).
    """
    z = _slip_command_sine(state, target_y, gains, length)
    steering = _clip(ca.atan(2 * ca.tan(ca.asin(z))), -gains.max_steering, gains.max_steering)
    slip_sine = _clip(z, -gains.max_slip_sine, gains.max_slip_sine)
    acceleration = (1 / gains.tau_acc) * (target_speed - state[SPEED])
    return TrackingControls(acceleration, steering, slip_sine)
