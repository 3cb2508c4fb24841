"""The kinematic bicycle, integrated as highway-env 1.12 does it (to rounding).

highway-env's `Vehicle.step(dt)` is one explicit-Euler step of a bicycle
model whose wheelbase is half the vehicle length, with the slip angle
``beta = arctan(tan(steering) / 2)``; before it, `Vehicle.clip_actions` caps the
acceleration so that the speed is pulled back inside [MIN_SPEED, MAX_SPEED]
rather than clipped. The expressions below repeat those operations, except
that the pose advances with sin β and cos β = sqrt(1 - sin²β) (|β| ≤ π/2) and
the angle-sum formulas for cos(heading + β) and sin(heading + β): equal in real
arithmetic, so a CasADi evaluation agrees with highway-env to rounding. The
tracking law hands the frame sin β directly (`bicycle_step_at_slip`).

The functions are written on CasADi expressions (`SX` or `MX`), so the monitor's
prediction and the fallback's optimal-control problem share them.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from rtaa.errors import ConfigError

__all__ = [
    "ACCELERATION",
    "FUEL",
    "HEADING",
    "SPEED",
    "STATE_SIZE",
    "STEERING",
    "BicycleParams",
    "X",
    "Y",
    "bicycle_step",
    "bicycle_step_at_slip",
    "limit_acceleration",
]

# Layout of the model state (x, y, heading, speed, fuel used) and of the
# low-level controls (acceleration, steering), shared by every function here.
X, Y, HEADING, SPEED, FUEL = range(5)
STATE_SIZE = 5
ACCELERATION, STEERING = range(2)


@dataclass(frozen=True)
class BicycleParams:
    """Geometry and speed limits of the vehicle (highway-env's `Vehicle` defaults)."""

    length: float = 5.0
    """Vehicle length, m; the bicycle's wheelbase is length / 2 (`Vehicle.LENGTH`)."""
    max_speed: float = 40.0
    """Speed above which the acceleration is capped, m/s (`Vehicle.MAX_SPEED`)."""
    min_speed: float = -40.0
    """Speed below which the acceleration is raised, m/s (`Vehicle.MIN_SPEED`)."""

    def __post_init__(self) -> None:
        if not self.length > 0:
            raise ConfigError(f"vehicle length must be positive, found {self.length} m")
        if not self.min_speed < self.max_speed:
            raise ConfigError(
                f"speed limits are inverted: min {self.min_speed} m/s ≥ max {self.max_speed} m/s"
            )


def limit_acceleration(speed: ca.SX, acceleration: ca.SX, params: BicycleParams) -> ca.SX:
    """The acceleration highway-env applies: `clip_actions` pulls speed back into range.

    Above `max_speed` the acceleration is at most ``max_speed - speed`` (1/s
    gain, so the speed decays towards the limit); below `min_speed` at least
    ``min_speed - speed``; otherwise unchanged.
    """
    return ca.if_else(
        speed > params.max_speed,
        ca.fmin(acceleration, 1.0 * (params.max_speed - speed)),
        ca.if_else(
            speed < params.min_speed,
            ca.fmax(acceleration, 1.0 * (params.min_speed - speed)),
            acceleration,
        ),
    )


def bicycle_step(
    state: ca.SX, acceleration: ca.SX, steering: ca.SX, dt: float, params: BicycleParams
) -> ca.SX:
    """One frame of `Vehicle.step(dt)`: the next (x, y, heading, speed), a 4-vector.

    `state` holds at least (x, y, heading, speed); `acceleration` must already
    be limited (`limit_acceleration`). Position and heading advance with the
    speed at the start of the frame, then the speed with the acceleration.
    """
    slip_sine = ca.sin(ca.atan(1 / 2 * ca.tan(steering)))
    return bicycle_step_at_slip(state, acceleration, slip_sine, dt, params)


def bicycle_step_at_slip(
    state: ca.SX, acceleration: ca.SX, slip_sine: ca.SX, dt: float, params: BicycleParams
) -> ca.SX:
    """`bicycle_step` given sin β of the slip angle β ∈ [-π/2, π/2] instead of the steering."""
    x, y, heading, speed = state[X], state[Y], state[HEADING], state[SPEED]
    slip_cosine = ca.sqrt(1 - slip_sine * slip_sine)
    heading_cosine, heading_sine = ca.cos(heading), ca.sin(heading)
    return ca.vertcat(
        x + speed * (heading_cosine * slip_cosine - heading_sine * slip_sine) * dt,
        y + speed * (heading_sine * slip_cosine + heading_cosine * slip_sine) * dt,
        heading + speed * slip_sine / (params.length / 2) * dt,
        speed + acceleration * dt,
    )
