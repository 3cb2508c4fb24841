"""Who is responsible for a platform violation the real world produced: RSS's rules.

Responsibility-Sensitive Safety (Shalev-Shwartz, Shammah and Shashua, 2017,
"On a Formal Model of Safe and Scalable Self-driving Cars") blames the rear
vehicle for a gap it did not keep, and a vehicle that cuts in for the gap it
leaves. The ground-truth oracle (`rtaa.sim.oracle`) applies these rules to what
highway-env really did between the decision instant t and the successor at which
S_p was violated, for the ego and the one other vehicle j involved
(`nearest_vehicle` for a gap, `ttc_leader` for a TTC, the crash partner for a
collision). Lanes are nearest lane centres (`rtaa.model.platform.lane_index`);
a vehicle *changed lanes* when its lane at the violation is not its lane at t.

- **j ahead** of the ego: the ego, the rear, is responsible — unless j changed
  lanes (into the ego's lane) and the ego did not, or j braked harder than RSS
  lets the front vehicle brake.
- **j behind**: j, the rear, is responsible — unless the ego changed lanes into
  j's lane (the ego cut in) and j did not, or the ego braked harder than RSS lets
  the front vehicle brake.
- **side by side** (footprints overlapping longitudinally): whoever changed
  lanes; the ego when both or neither did.

Ahead, behind or side by side is read at the violation; when the footprints
overlap longitudinally there (as a rear-end collision's do), at the latest
earlier instant t, t + Δ, ... at which they did not, so that a collision is
judged by how the two vehicles met. Side by side means they overlapped at every
instant.

RSS's proper response lets the front vehicle brake at most a_max,brake
(`BRAKE_LIMIT`, highway-env's IDM clip): a rear vehicle that kept its safe
distance can still hit a front one that brakes harder, so a hard brake makes the
front vehicle responsible. The ego's deceleration is the tracking law's
(`rtaa.model.tracking`: (v − v_target) / τ_acc, largest at each period's first
frame); another vehicle's is its mean over each period (IDM clips every frame's
at 6 m/s², so only a crashed vehicle, which brakes at v per second, exceeds it).

When the two are in different lanes at the violation (a gap broken across a
lane line, a vehicle still between lanes) the conflict is lateral and lane
indices cannot say who moved: the vehicle whose centre moved towards the
other's by more than `LATERAL_TOLERANCE` since t is responsible, the ego when
both or neither did (RSS's lateral rule, with the benefit of the doubt against
the ego, so that a monitor's false accept is not hidden as another's fault).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Literal

import numpy as np

from rtaa.model.platform import gap, lane_index, ttc
from rtaa.model.reachable import TrafficBounds
from rtaa.model.state import MonitorInput
from rtaa.model.tracking import TrackingGains
from rtaa.spec.mission import Mission

__all__ = [
    "BRAKE_LIMIT",
    "LATERAL_TOLERANCE",
    "Party",
    "nearest_vehicle",
    "responsible",
    "ttc_leader",
]

Party = Literal["ego", "other"]
"""Who answers for a platform violation: the ego or the other vehicle involved."""

LATERAL_TOLERANCE = 0.25
"""Lateral movement towards the other vehicle, m, beyond which a vehicle moved
towards it (lane keeping in highway-env holds the centre far closer than this)."""

BRAKE_LIMIT = TrafficBounds().max_braking
"""a_max,brake: the hardest braking RSS allows the front vehicle, m/s² (the traffic
model's bound on highway-env's IDM vehicles, 6 m/s²)."""

_TAU_ACC = TrackingGains().tau_acc

Order = Literal["ahead", "behind", "beside"]


def nearest_vehicle(
    mission: Mission, state: MonitorInput, among: np.ndarray | None = None
) -> int | None:
    """Index (in `state.others`) of the vehicle whose footprint is nearest the ego's —
    the one that gives the gap of `rtaa.model.platform.gap` — of those `among` marks
    (a boolean mask; default all); None when there is none."""
    others = state.others
    n = len(others)
    candidates = np.ones(n, dtype=bool) if among is None else np.asarray(among, dtype=bool)
    if not candidates.any():
        return None
    car = mission.vehicle
    # One vehicle per row: the gap of the definition, taken to each vehicle alone.
    each = gap(np.full(n, state.x), np.full(n, state.y), others.x[:, None], others.y[:, None],
               car.length, car.width)
    return int(np.argmin(np.where(candidates, each, np.inf)))


def ttc_leader(mission: Mission, state: MonitorInput) -> int | None:
    """Index (in `state.others`) of the leader that gives the ego's TTC
    (`rtaa.model.platform.ttc`, with the lane of the command held), the nearest such
    leader on a tie; None when the TTC is infinite."""
    others = state.others
    n = len(others)
    if n == 0:
        return None
    road, car = mission.road, mission.vehicle
    lane = lane_index(state.y, road.lane_width, road.lanes)

    def time(xs: np.ndarray, ys: np.ndarray, vs: np.ndarray, ego: np.ndarray) -> np.ndarray:
        return ttc(ego * state.x, ego * state.speed, ego * lane, xs, ys, vs, car.length,
                   car.width, road.lane_width, ego * state.target_lane)

    whole = float(time(others.x, others.y, others.vx, np.ones(())))
    if not np.isfinite(whole):
        return None
    alone = time(others.x[:, None], others.y[:, None], others.vx[:, None], np.ones(n))
    candidates = np.flatnonzero(alone == whole)
    if candidates.size == 0:  # cannot happen: the TTC is one vehicle's
        return None
    return int(candidates[np.argmin(others.x[candidates])])


def _lane(mission: Mission, y: float) -> int:
    road = mission.road
    return int(lane_index(y, road.lane_width, road.lanes))


def _order(path: Sequence[MonitorInput], other: int, length: float) -> Order:
    """Where j is relative to the ego: at the violation (path[-1]), or at the latest
    earlier instant at which their footprints did not overlap longitudinally."""
    for state in reversed(path):
        ahead = float(state.others.x[other]) - state.x
        if ahead >= length:
            return "ahead"
        if ahead <= -length:
            return "behind"
    return "beside"


def _braked_hard(path: Sequence[MonitorInput], other: int | None) -> bool:
    """Whether the ego (`other` None) or vehicle `other` braked harder than
    `BRAKE_LIMIT` at some frame of `path`."""
    for before, after in itertools.pairwise(path):
        if other is None:
            # The tracking law's deceleration is largest at the period's first frame.
            braking = (before.speed - after.target_speed) / _TAU_ACC
        else:
            elapsed = after.time - before.time
            slower = float(before.others.speed[other]) - float(after.others.speed[other])
            braking = slower / elapsed if elapsed > 0 else 0.0
        if braking > BRAKE_LIMIT:
            return True
    return False


def _moved_towards(own_then: float, own_now: float, target: float) -> bool:
    return abs(target - own_then) - abs(target - own_now) > LATERAL_TOLERANCE


def _lateral(path: Sequence[MonitorInput], other: int) -> Party:
    then, now = path[0], path[-1]
    other_then, other_now = float(then.others.y[other]), float(now.others.y[other])
    ego_moved = _moved_towards(then.y, now.y, other_now)
    other_moved = _moved_towards(other_then, other_now, now.y)
    return "other" if other_moved and not ego_moved else "ego"


def responsible(mission: Mission, path: Sequence[MonitorInput], other: int | None) -> Party:
    """Who answers for the platform violation at the end of `path`.

    `path` holds the world at the decision instant t first, then at every successor
    up to the one with the violation (the same vehicles in the same order in each);
    `other` indexes the vehicle involved in their `others`, None when none is
    (the road margin, off road: always the ego's).
    """
    if other is None:
        return "ego"
    then, now = path[0], path[-1]
    ego_then, ego_now = _lane(mission, then.y), _lane(mission, now.y)
    other_then = _lane(mission, float(then.others.y[other]))
    other_now = _lane(mission, float(now.others.y[other]))
    if ego_now != other_now:
        return _lateral(path, other)
    ego_changed, other_changed = ego_then != ego_now, other_then != other_now
    order = _order(path, other, mission.vehicle.length)
    if order == "behind":
        cut_in = ego_changed and not other_changed
        return "ego" if cut_in or _braked_hard(path, None) else "other"
    if order == "ahead" and _braked_hard(path, other):
        return "other"
    return "other" if other_changed and not ego_changed else "ego"
