"""Where the other vehicles can be: reachable sets per successor step.

The monitor cannot know what the other vehicles will do over its horizon, so
S_p is checked against every position they could occupy. For a vehicle seen at
(x, y, vx) now, its reachable set τ seconds later is a box

    x ∈ [x + d_low(τ), x + d_high(τ)],   y ∈ [y − r(τ), y + r(τ)],
    speed ∈ [v_low(τ), v_high(τ)],

under bounded longitudinal acceleration a ∈ [−b, a_max] around constant
velocity, with the speed kept in [0, v_cap], and a bounded lateral reach r(τ).
d_low is full braking until standstill; d_high full acceleration until v_cap.

The default bounds (`TrafficBounds`) are those of highway-env 1.12's
`IDMVehicle`, the traffic every rtaa world spawns, and hold for every such
vehicle that has not crashed:

- **a_max = 3 m/s²** — IDM's acceleration is COMFORT_ACC_MAX·(1 − (v/v₀)^δ)
  minus a non-negative interaction term, so it never exceeds COMFORT_ACC_MAX
  (the ACC_MAX = 6 m/s² clip is never reached upwards);
- **b = 6 m/s²** — `IDMVehicle.act` clips the acceleration to ±ACC_MAX, so the
  hardest braking is 6 m/s² (the IDM interaction term can ask for more; the clip
  wins). COMFORT_ACC_MIN = −5 m/s² is only IDM's *desired* deceleration;
- **v_cap = max(current speed, speed limit)** — IDM's target speed is clipped
  to the lane's speed limit and the free-road term is negative above it;
- **r(τ) = 1 m + 4 m/s · τ** — highway-env's lateral controller, driven by
  MOBIL, which starts at most one lane change per LANE_CHANGE_DELAY = 1 s and
  only once the previous one has crossed into its new lane. Simulating that
  fastest lane-changing policy with the controller's own law (rtaa.model,
  4 m lanes, 2–40 m/s) gives at most 2.9 m in 0.5 s, 3.9 m in 1 s and 3.9 m per
  further second; the bound stays above it at every τ.

The discrete Euler integration highway-env uses (position advanced with the
speed at the start of each frame) moves a braking vehicle further and an
accelerating one less far than the continuous formulas, so the continuous
interval contains the discrete one.

Not covered: a crashed vehicle (highway-env brakes it with a = −v, harder than
6 m/s² above 6 m/s), and reversing (IDM can command a negative speed at a
standstill behind a very close leader). Both are documented exceptions, not
silent ones; pass other `TrafficBounds` for other traffic.

Sound sets are wide: over a few seconds a leader may brake to a standstill
and a neighbour may cut in, so in dense traffic most commands are rejected at
H ≥ 2 (bench/monitor_soundness.py measures how many the oracle would have
admitted). `TRAFFIC_MODELS["nominal"]` is the unsound alternative a
constant-velocity, lane-keeping prediction makes: every bound 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rtaa.model.state import OtherVehicles

__all__ = ["TRAFFIC_MODELS", "ReachableSets", "TrafficBounds", "reachable_sets", "traffic_bounds"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TrafficBounds:
    """What the other vehicles can do, as bounds (defaults: highway-env's IDMVehicle)."""

    max_acceleration: float = 3.0
    """a_max: largest longitudinal acceleration, m/s² (IDM's COMFORT_ACC_MAX); ≥ 0."""
    max_braking: float = 6.0
    """b: largest braking deceleration, m/s² (IDMVehicle's ACC_MAX clip); ≥ 0."""
    lateral_speed: float = 4.0
    """Growth of the lateral reach r(τ), m/s (one 4 m lane per MOBIL decision period)."""
    lateral_offset: float = 1.0
    """r(0⁺): lateral reach of a lane change already under way, m."""

    def __post_init__(self) -> None:
        for name in ("max_acceleration", "max_braking", "lateral_speed", "lateral_offset"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"traffic bound {name} must be finite and ≥ 0, found {value}")

    def lateral_reach(self, tau: npt.ArrayLike) -> Array:
        """r(τ): how far a vehicle can move sideways in τ s, m."""
        return self.lateral_offset + self.lateral_speed * np.asarray(tau, dtype=float)


TRAFFIC_MODELS: dict[str, TrafficBounds] = {
    "highway-env": TrafficBounds(),
    "nominal": TrafficBounds(0.0, 0.0, 0.0, 0.0),
}
"""Named traffic models: ``"highway-env"`` (sound for its IDM/MOBIL traffic, the
default) and ``"nominal"`` (constant velocity in the lane: not sound)."""


def traffic_bounds(model: TrafficBounds | str | None) -> TrafficBounds:
    """`model` itself, the named one of `TRAFFIC_MODELS`, or the default for None."""
    if model is None:
        return TRAFFIC_MODELS["highway-env"]
    if isinstance(model, TrafficBounds):
        return model
    try:
        return TRAFFIC_MODELS[model]
    except KeyError:
        known = ", ".join(sorted(TRAFFIC_MODELS))
        raise KeyError(f"no traffic model named {model!r}; known: {known}") from None


@dataclass(frozen=True)
class ReachableSets:
    """Boxes the other vehicles can be in, shape (K, M): K instants, M vehicles."""

    x_low: Array
    x_high: Array
    """Longitudinal position of the centre, m."""
    y_low: Array
    y_high: Array
    """Lateral position of the centre, m."""
    speed_low: Array
    speed_high: Array
    """Longitudinal speed, m/s."""

    @classmethod
    def exact(cls, others: OtherVehicles) -> ReachableSets:
        """The degenerate sets of vehicles seen exactly (K = 1): now, not predicted."""
        x, y, v = (np.asarray(a, dtype=float)[None, :] for a in (others.x, others.y, others.vx))
        return cls(x, x, y, y, v, v)

    def at(self, k: int) -> ReachableSets:
        """The sets at instant index `k` alone (K = 1)."""
        part = slice(k, k + 1)
        return ReachableSets(
            self.x_low[part], self.x_high[part], self.y_low[part], self.y_high[part],
            self.speed_low[part], self.speed_high[part],
        )

    def __len__(self) -> int:
        return int(self.x_low.shape[0])


# Divisions by a bound use at least this, so that a bound of 0 (constant velocity)
# takes the unbraked / unaccelerated branch of the formulas below.
_TINY = 1e-12


def _braking_distance(speed: Array, tau: Array, braking: float) -> Array:
    """Distance covered in τ braking at `braking` until standstill, m."""
    b = max(braking, _TINY)
    return np.where(tau < speed / b, speed * tau - 0.5 * braking * tau**2, speed**2 / (2 * b))


def _accelerating_distance(speed: Array, cap: Array, tau: Array, accel: float) -> Array:
    """Distance covered in τ accelerating at `accel` until the speed reaches `cap`, m."""
    a = max(accel, _TINY)
    free = speed * tau + 0.5 * accel * tau**2
    capped = cap * tau - (cap - speed) ** 2 / (2 * a)
    return np.where(tau < (cap - speed) / a, free, capped)


def reachable_sets(
    others: OtherVehicles,
    times: npt.ArrayLike,
    speed_limit: float,
    bounds: TrafficBounds | None = None,
) -> ReachableSets:
    """Reachable sets of `others` at each of `times` (s from now, ≥ 0), shape (K, M).

    Speeds below 0 are taken as 0 (vehicles do not reverse); `speed_limit`
    (m/s) is the road's, which bounds IDM's target speed.
    """
    b = bounds or TrafficBounds()
    tau = np.asarray(times, dtype=float).reshape(-1, 1)
    x = np.asarray(others.x, dtype=float)[None, :]
    y = np.asarray(others.y, dtype=float)[None, :]
    v = np.maximum(np.asarray(others.vx, dtype=float), 0.0)[None, :]
    cap = np.maximum(v, speed_limit)
    reach = b.lateral_reach(tau)
    return ReachableSets(
        x_low=x + _braking_distance(v, tau, b.max_braking),
        x_high=x + _accelerating_distance(v, cap, tau, b.max_acceleration),
        y_low=y - reach,
        y_high=y + reach,
        speed_low=np.maximum(v - b.max_braking * tau, 0.0),
        speed_high=np.minimum(v + b.max_acceleration * tau, cap),
    )
