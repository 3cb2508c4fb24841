"""The rows of the MPC fallback's speed problem along one lane plan, and their check.

`Traffic` predicts every other vehicle once per solve with the monitor's
traffic model (`rtaa.model.reachable`): per checked step, the lowest position
of a vehicle ahead, the highest of one behind, the lowest speed. `PlanRows`
then decides, from the plan's exact rollout, which rows of
`rtaa.fallback.speed_ocp` hold at which step:

- a vehicle is *near* at a step when its reachable lateral band comes within
  the platform gap (plus the margin) of the ego's footprint: its gap row holds;
- a vehicle ahead is *counted* when its band meets the band of the ego's lane at
  the step's start or end, or of the commanded lane (the monitor's TTC rule, which
  it applies at every frame): its TTC row holds;
- the `SLOTS` near or counted vehicles with the least headway along the rollout
  are the QP's; every near or counted vehicle, in a slot or not, is checked on
  the rollout (`violation`), so a plan is called admissible-looking only when
  no vehicle the monitor would see breaks a row;
- the centre stays short of a restricted region ahead whose band the footprint
  would overlap, and of a checkpoint window's end until its lane is reached (the
  cap x̄_k); entering a region's band inside its stretch — one the ego is
  already beside, where no cap can help — makes the plan inadmissible;
- the progress row: far enough along that, at the speed limit afterwards, the
  goal fits the time budget and every unvisited checkpoint its deadline.

The mission's temporal rules are not modelled; the monitor's own check of the
plan (the assurance loop) enforces them.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from rtaa.fallback.lane_plans import LanePlan
from rtaa.fallback.speed_ocp import rows_per_step
from rtaa.model.platform import lane_index
from rtaa.model.reachable import predicted_sets
from rtaa.model.state import MonitorInput
from rtaa.spec.formula import Overlaps
from rtaa.spec.predicates import in_restricted

if TYPE_CHECKING:
    from rtaa.fallback.mpc import MPCFallback

__all__ = ["SLOTS", "PlanRows", "Traffic"]

SLOTS = 4
"""Vehicles the speed problem constrains; the rest of the near ones are checked only."""

_FAR = 1e6
"""Position of the empty slot, m (its rows never hold)."""


class Traffic:
    """Every other vehicle's reachable bounds at the end of every checked step (one
    computation per solve). Index 0 is an empty vehicle parked far away."""

    def __init__(self, fallback: MPCFallback, inp: MonitorInput) -> None:
        others = inp.others
        times = (np.arange(fallback.checked_steps) + 1) * fallback.settings.step
        chosen = type(others)(
            np.concatenate([[_FAR], others.x]), np.concatenate([[-_FAR], others.y]),
            np.concatenate([[0.0], others.vx]), np.concatenate([[0.0], others.vx]),
            np.zeros(len(others) + 1), np.zeros(len(others) + 1, dtype=int),
        )  # fmt: skip
        period = fallback.config.step_duration
        road = fallback.mission.road
        sets = predicted_sets(chosen, inp.y, times, road, fallback.traffic, period,
                              ego_x=inp.x, ego_speed=inp.speed,
                              length=fallback.mission.vehicle.length,
                              frame_dt=fallback.config.frame_dt)
        self.side = np.where(chosen.x > inp.x, 1.0, -1.0)
        self.side[0] = 1.0
        """+1 ahead (centre ahead of the ego's), −1 behind."""
        self.exempt = np.zeros(len(chosen), dtype=bool) if sets.exempt is None else (
            sets.exempt[0] & (self.side < 0))
        """Followers the traffic model leaves out (behind, in the ego's lane)."""
        self.bound = np.where(self.side[None, :] > 0, sets.x_low, sets.x_high)
        """Position bound per step and vehicle, (N, M): lowest ahead, highest behind."""
        self.lowest = sets.speed_low
        """Lowest speed per step and vehicle, m/s."""
        self.y = chosen.y
        self.reach = fallback.traffic.lateral_reach(
            np.minimum(times, fallback.traffic.bounded_time(period)))[:, None]
        """Lateral reach per step, (N, 1), m."""


class PlanRows:
    """The rows along one lane plan, built from one of its exact rollouts."""

    def __init__(
        self, fallback: MPCFallback, inp: MonitorInput, plan: LanePlan, frames: np.ndarray,
        traffic: Traffic,
    ) -> None:
        mission, s = fallback.mission, fallback.settings
        road, car, limits = mission.road, mission.vehicle, mission.platform
        n, m = fallback.checked_steps, fallback.frames_per_step
        self.fallback, self.plan, self.inp, self.m, self.n = fallback, plan, inp, m, n
        self.frame_dt = fallback.config.frame_dt
        self.length, self.time_gap, self.gap = car.length, limits.ttc, limits.gap
        ends = frames[m - 1 :: m]
        x_e, ey = ends[:, 0], ends[:, 1][:, None]
        dy = np.abs(traffic.y[None, :] - ey) - (traffic.reach + car.width)
        near = (dy < limits.gap + s.margin) & ~traffic.exempt[None, :]
        lane_now = lane_index(ends[:, 1], road.lane_width, road.lanes)
        targets = np.array([plan.lane_at(min(k, s.horizon - 1)) for k in range(n)])
        band = road.lane_width / 2 + car.width / 2
        # The lane each step starts in too: the monitor counts TTC at every frame, and a
        # step's frames before the lane line is crossed count the lane left behind.
        lane_then = np.concatenate([lane_index(inp.y, road.lane_width, road.lanes)[None],
                                    lane_now[:-1]])
        centre = np.minimum.reduce([
            np.abs(traffic.y[None, :] - lanes[:, None] * road.lane_width)
            for lanes in (lane_now, lane_then, targets)
        ])
        counted = (centre < band + traffic.reach) & (traffic.side[None, :] > 0)
        near[:, 0] = counted[:, 0] = False
        headway = traffic.side[None, :] * (traffic.bound - x_e[:, None]) - car.length
        closest = np.where(near | counted, headway, math.inf).min(axis=0)
        relevant = np.flatnonzero(np.isfinite(closest))
        order = relevant[np.argsort(closest[relevant], kind="stable")]
        picked = np.concatenate([order[:SLOTS], np.zeros(SLOTS - min(SLOTS, order.size), int)])
        self.relevant = order
        """Every near or counted vehicle, least headway first (checked on the rollout)."""
        self.near, self.counted, self.traffic = near, counted, traffic
        self.side = traffic.side[picked]
        self.bound = traffic.bound[:, picked]
        """a_ik of the QP's slots, (N, SLOTS)."""
        self.lowest = traffic.lowest[:, picked]
        rows = rows_per_step(SLOTS)
        lbg = np.full((n, rows), -math.inf)
        ubg = np.full((n, rows), math.inf)
        lbg[:, 0], ubg[:, 0] = -s.max_braking, s.max_acceleration
        lbg[:, 1 : 1 + SLOTS] = np.where(near[:, picked], car.length + limits.gap + s.margin,
                                         -math.inf)
        lbg[:, 1 + SLOTS : 1 + 2 * SLOTS] = np.where(counted[:, picked], s.margin, -math.inf)
        ubg[:, -1] = self._caps(ends, lane_now)
        self.need = self._need() + s.margin
        self.lbg = np.concatenate([lbg.ravel(), [self.need]])
        self.ubg = np.concatenate([ubg.ravel(), [math.inf]])
        # The QP keeps `margin` to every position row, which absorbs the difference
        # between its linear model and the exact rollout; the rollout is held to the
        # stated rows themselves (acceleration rows exactly, to solver precision).
        slack = np.full((n, rows), s.margin)
        slack[:, 0] = 1e-6
        self.tolerance = np.concatenate([slack.ravel(), [s.margin]])

    def _caps(self, ends: np.ndarray, lane_now: np.ndarray) -> np.ndarray:
        """x̄_k: the centre stays short of restricted regions ahead the footprint would
        overlap, and of a checkpoint window's end until the checkpoint's lane is reached."""
        f, mission = self.fallback, self.fallback.mission
        margin = f.settings.margin
        cap = np.full(self.n, math.inf)
        for region in mission.restricted:
            atom = in_restricted(region, mission.road, mission.vehicle)
            half = atom.half_width + margin
            overlaps = (ends[:, 1] + half > atom.y_low) & (ends[:, 1] - half < atom.y_high)
            if self.inp.x < region.start:
                cap = np.where(overlaps, np.minimum(cap, region.start - margin), cap)
        checkpoint = f.lanes.next_checkpoint(self.inp.x, self.inp.visited)
        if checkpoint is not None and self.plan.final == checkpoint.lane:
            outside = lane_now != checkpoint.lane
            cap = np.where(outside, np.minimum(cap, checkpoint.end - margin), cap)
        return cap

    def _need(self) -> float:
        """How far the plan must get so that, at the speed limit after it, the goal fits
        the time budget and every unvisited checkpoint its deadline."""
        f, mission, inp = self.fallback, self.fallback.mission, self.inp
        v, end = mission.road.speed_limit, inp.time + self.n * f.settings.step
        need = -math.inf
        if mission.budget.time is not None:
            need = max(need, mission.goal.start - v * (mission.budget.time - end))
        for checkpoint in mission.checkpoints:
            if checkpoint.deadline is not None and checkpoint.name not in inp.visited:
                need = max(need, checkpoint.start - v * (checkpoint.deadline - end))
        return need

    def cosines(self, frames: np.ndarray) -> np.ndarray:
        """c_f of each frame (m, N): the forward share of the speed on the rollout `frames`."""
        x = np.concatenate([[self.inp.x], frames[:, 0]])
        v = np.concatenate([[self.inp.speed], frames[:-1, 3]])
        moving = np.abs(v) > 1e-9
        c = np.where(moving, np.diff(x) / np.where(moving, v, 1.0) / self.frame_dt, 1.0)
        return c.reshape(self.n, self.m).T

    def violation(self, frames: np.ndarray, speeds: np.ndarray, v0: float) -> float:
        """The largest amount by which a stated row fails on the exact rollout `frames`
        (the rollout these rows were built from), m or m/s² (0: none). The QP kept its
        `margin` to every position row; the rollout is held to the rows themselves, and
        every near or counted vehicle is checked, in a slot or not. The progress row is
        soft (a late plan can still be the best) and not checked."""
        s = self.fallback.settings
        ends = frames[self.m - 1 :: self.m]
        x, v = ends[:, 0], ends[:, 3]
        starts = np.concatenate([[v0], ends[:-1, 3]])
        held = speeds[np.minimum(np.arange(self.n), len(speeds) - 1)]
        acceleration = (held - starts) / self.fallback.config.gains.tau_acc
        beyond = np.maximum(acceleration - s.max_acceleration, -s.max_braking - acceleration)
        too_hard = float(np.max(beyond))
        caps = self.ubg[:-1].reshape(self.n, -1)[:, -1] + s.margin
        too_far = float(np.max(x - caps))
        return max(
            too_hard if too_hard > 1e-6 else 0.0, max(too_far, 0.0), self._vehicles(x, v),
            self._restricted(frames), self._off_road(frames),
        )  # fmt: skip

    def _vehicles(self, x: np.ndarray, v: np.ndarray) -> float:
        """The worst gap or TTC row of any near or counted vehicle, m (0: all hold)."""
        t, i = self.traffic, self.relevant
        if i.size == 0:
            return 0.0
        headway = t.side[i][None, :] * (t.bound[:, i] - x[:, None]) - self.length
        gap = np.where(self.near[:, i], self.gap - headway, -math.inf)
        closing = headway - self.time_gap * (v[:, None] - t.lowest[:, i])
        ttc = np.where(self.counted[:, i], -closing, -math.inf)
        return float(max(0.0, np.max(gap), np.max(ttc)))

    def _restricted(self, frames: np.ndarray) -> float:
        """1 when the footprint enters a restricted region's band inside its stretch at
        some frame (and did not overlap it at the start), else 0."""
        mission, inp = self.fallback.mission, self.inp
        start = np.array([[inp.x, inp.y]])
        for region in mission.restricted:
            atom = in_restricted(region, mission.road, mission.vehicle)
            if _inside(atom, start).any():
                continue  # already inside: not this plan's doing
            if _inside(atom, frames).any():
                return 1.0
        return 0.0

    def _off_road(self, frames: np.ndarray) -> float:
        """How far the footprint leaves the road on `frames`, m, for an ego that starts on
        it (0 otherwise: a plan cannot undo where the ego already is)."""
        road, car = self.fallback.mission.road, self.fallback.mission.vehicle
        edge = road.lane_width / 2 - car.width / 2

        def margin(y: np.ndarray) -> np.ndarray:
            return np.minimum(y + edge, (road.lanes - 1) * road.lane_width + edge - y)

        if float(margin(np.array([self.inp.y]))[0]) < 0:
            return 0.0
        return float(max(0.0, -np.min(margin(frames[:, 1]))))


def _inside(atom: Overlaps, frames: np.ndarray) -> np.ndarray:
    """Per frame (rows x, y, ...): the footprint overlaps the atom's band in its stretch."""
    x, y = frames[:, 0], frames[:, 1]
    lateral = (y + atom.half_width > atom.y_low) & (y - atom.half_width < atom.y_high)
    return lateral & (x >= atom.start) & (x <= atom.end)
