"""The successor-safe monitor's hot path: one compiled CasADi Function on buffers.

`AdmissibilityKernel` evaluates, for a command per simulation frame over the
horizon (a command held over the horizon is that command repeated; a fallback's
`CommandPlan` gives its own rows, `CommandPlan.per_frame`):

1. every simulation frame of the ego's prediction — the shared model's `frame`
   Function (`rtaa.model.VehicleModel`) accumulated over F frames per period,
   each frame toward the lane the world executes (its command's lane, at most
   one lane from the lane the *period* starts in, as `VehicleModel.step` and
   the world's `executable_lane` take it), so the decision-instant successors
   x̂_{t+k} are its frames kF − 1;
2. S_p at every predicted frame against the other vehicles' reachable sets,
   for all vehicles and all frames at once: the worst-case gap, TTC, road
   margin and (responsibility-aware traffic) RSS safe distance, and the first
   frame with a violated predicate, reported at its period's k (the same
   definitions as `rtaa.monitor.admissible` / `rtaa.model.reachable`, which
   the tests hold this to). Checking only the successors would miss a
   collision between two of them; TTC also counts the band of the lane each
   frame drives toward. The frames are judged against the vehicles that can
   make S_p fail somewhere over the horizon (`_relevant`: the others keep every
   limit at every frame, by bounds on both ranges), gathered into a table of 1, 2
   or 4 rows, and against all vehicles when more are relevant: the verdict, its
   frame and its value are those of all vehicles, for a fraction of the work.
   Four rows and all vehicles run block by block (`_all_vehicles_step`): in an
   episode the library's code is cold and fetched at every decision, so code
   size costs time; one block's code serves any number of vehicles.
   The successors' gap and TTC themselves (which a rule of the mission may read)
   are computed against every vehicle (`exact_values`);
3. for each region atom of the mission (``at`` checkpoint / goal, ``in``
   restricted region), the first frame strictly between two successors at
   which the ego enters it. Stepping the automaton at decision instants alone
   would jump over a checkpoint stretch or a restricted corner shorter than a
   period's travel; the monitor also steps it on these frames;
4. a checksum that is not finite when some input is not finite.

The mission's geometry and limits are a parameter vector, not constants, so
one Function serves every mission with the same structure: the cache key is
(model configuration, H, vehicle slots, region slots, `exact_values`); see
`rtaa.model.compiled` for the build and its on-disk cache. Vehicles are
padded to a multiple of `SLOT_BLOCK` with parked vehicles far ahead, regions
with empty ones. Given the mission's compiled S_m
(`rtaa.monitor.mission_kernel.mission_function`), the kernel is the mission's
own: that Function wrapped with S_m on its outputs, one compiled call per
decision.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import TypeVar

import casadi as ca
import numpy as np
import numpy.typing as npt

from rtaa.errors import ConfigError
from rtaa.model import lanes as lanes_rule
from rtaa.model.compiled import compiled, compiled_library, model_config, shared_model
from rtaa.model.predictor import bind_buffers
from rtaa.model.reachable import TrafficBounds
from rtaa.model.rss import rss_distance
from rtaa.model.state import MonitorInput
from rtaa.model.vehicle import ModelConfig, VehicleModel
from rtaa.monitor.admissible import gap_limit, region_atoms
from rtaa.monitor.kernel_parameters import AT, OVERLAPS, KernelParameters, RegionRow
from rtaa.spec.automaton import MissionState
from rtaa.spec.formula import AtRegion
from rtaa.spec.mission import Mission

__all__ = [
    "SLOT_BLOCK",
    "STEP_EVENT",
    "STEP_GAP",
    "STEP_LANE",
    "STEP_ROAD_MARGIN",
    "STEP_TTC",
    "AdmissibilityKernel",
    "lane_of",
    "region_slots",
]

SLOT_BLOCK = 4
"""Vehicle slots come in blocks of this many (fewer compiled variants)."""

# Columns of `AdmissibilityKernel.steps`, one row per successor k = 1..H.
STEP_GAP, STEP_TTC, STEP_ROAD_MARGIN, STEP_LANE, STEP_EVENT = range(5)

_HEAD = 8
"""The head buffer's ego[5], held-command flag, lane and speed; S_m's inputs follow."""

_PARKED = 1e9
"""x of an empty vehicle slot, m: far enough ahead to never matter."""

# The parameter vector: `KernelParameters`, then a `RegionRow` per region slot.
_SCALARS = KernelParameters.size()
_REGION = RegionRow.size()


_Symbolic = TypeVar("_Symbolic", ca.SX, ca.MX)


def lane_of(y: _Symbolic, lane_width: _Symbolic | float, lanes: _Symbolic | float) -> _Symbolic:
    """`rtaa.model.lanes.lane_of` on CasADi expressions: the lane whose centre is
    nearest to y, a tie to the lower index, clipped to the road."""
    return lanes_rule.lane_of(y, lane_width, lanes, lanes_rule.CASADI)


def _executable_lane(y: ca.SX, lane: ca.SX, config: ModelConfig) -> ca.SX:
    """The lane a period drives toward, as `VehicleModel.step` and the world take it
    (`rtaa.model.lanes.executable_lane`, the current lane from y as the model
    computes it); the command's own lane when the model knows no road."""
    if config.lanes is None:
        return lane
    current = lane_of(y, config.lane_width, config.lanes)
    return lanes_rule.executable_lane(lane, current, config.lanes, lanes_rule.CASADI)


# Columns of the per-vehicle table `_traffic` makes once per evaluation.
_X, _Y, _V, _CAP, _T_STOP, _T_CAP, _EXEMPT, _OBSERVED, _VX, _CUT_IN = range(10)
_COLUMNS = 10


def _rear_distance(v_rear: _Symbolic, v_front: _Symbolic, p: KernelParameters[_Symbolic]
                   ) -> _Symbolic:
    """RSS's d_min with a traffic vehicle as the rear (`TrafficBounds.follower_distance`)."""
    return rss_distance(v_rear, v_front, p.traffic_response, p.max_acceleration,
                        p.max_braking, p.max_braking, ca)


def _traffic_row() -> ca.Function:
    """What the reachable sets need of one vehicle and no frame changes:
    (other[5], ego[5], params) → row[10] = x, y, speed v, v_cap, time to a standstill
    under full braking, time to v_cap under full acceleration, exempt (1: a follower in
    the ego's lane at the decision instant, when the model exempts them — with
    `follower_distance`, only one at its RSS distance behind the ego), the observed
    course vx / v, the observed vx, and cut-in (1, with `follower_distance`: in another
    lane than the ego's, so the ego owes it its RSS distance where it drives into its
    band, `rtaa.model.reachable` 3' and 7)."""
    other = ca.SX.sym("other", 5)
    ego = ca.SX.sym("ego", 5)
    params = ca.SX.sym("params", _SCALARS)
    p = KernelParameters.of(params)
    # As rtaa.model.reachable: speeds below 0 are 0, and a bound of 0 (constant
    # velocity) divides by a tiny one.
    vx = ca.fmax(other[2], 0)
    v = ca.fmax(other[3], 0)
    cap = ca.fmax(v, p.speed_limit)
    stop = v / ca.fmax(p.max_braking, 1e-12)
    capped = (cap - v) / ca.fmax(p.max_acceleration, 1e-12)
    lane_w, lanes = p.lane_width, p.lanes
    own = lane_of(ego[1], lane_w, lanes)
    same_lane = lane_of(other[1], lane_w, lanes) == own
    exempt = ca.logic_and(p.exempts_followers > 0, same_lane)
    # With follower_distance, a follower is exempt only while it has its RSS distance.
    rear = _rear_distance(v, ca.fmax(ego[3], 0), p)
    keeps = ca.logic_or(p.follower_distance <= 0, ego[0] - other[0] - p.length >= rear)
    exempt = ca.logic_and(exempt, keeps)
    cut_in = ca.logic_and(p.follower_distance > 0, ca.logic_not(same_lane))
    # The lane-keeping models' progress share: the observed course (vx / v).
    observed = ca.if_else(v > 0, ca.fmin(vx / ca.fmax(v, 1e-12), 1), 1)
    row = ca.vertcat(other[0], other[1], v, cap, stop, capped, exempt, observed, vx, cut_in)
    return ca.Function("traffic_row", [other, ego, params], [ca.cse(row)])


def _traffic(others: ca.MX, ego: ca.MX, params: ca.MX) -> ca.MX:
    """The traffic table, [slots×9]: `_traffic_row` of each of `others`[slots×5] (a loop
    in the generated code)."""
    slots = others.shape[0]
    rows = _traffic_row().map("traffic", "serial", slots, [1, 2], [])
    return rows(others.T, ego, params).T


def _others_minimum(values: list[_Symbolic]) -> list[_Symbolic]:
    """For each entry, the minimum of all the other entries (inf when there is none):
    a running minimum from each end, 3 fmin per entry."""
    before: list[_Symbolic] = [math.inf]  # type: ignore[list-item]
    after: list[_Symbolic] = [math.inf]  # type: ignore[list-item]
    for value in values[:-1]:
        before.append(ca.fmin(before[-1], value))
    for value in values[:0:-1]:
        after.append(ca.fmin(after[-1], value))
    return [ca.fmin(b, a) for b, a in zip(before, reversed(after), strict=True)]


class _PlatformSymbols:
    """The inputs of S_p at one frame as SX symbols: the frame's state[5], tau, the lane
    it drives toward, the ego's deceleration into it, a traffic table of `rows` rows
    (`_traffic`) and the parameters."""

    def __init__(self, rows: int) -> None:
        self.successor = ca.SX.sym("successor", 5)
        self.tau, self.target = ca.SX.sym("tau"), ca.SX.sym("target")
        self.decel = ca.SX.sym("decel")
        self.traffic = ca.SX.sym("traffic", rows, _COLUMNS)
        self.params = ca.SX.sym("params", _SCALARS)

    def inputs(self) -> list[ca.SX]:
        return [self.successor, self.tau, self.target, self.decel, self.traffic, self.params]


def _platform_values(x: _PlatformSymbols, outside: ca.SX | None = None
                     ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """S_p's quantities at one frame against the table's vehicles: (gap, ttc, road margin,
    lane, RSS spare (inf when the model has no safe distance), each vehicle's x beyond
    which it surely hides every vehicle behind it from the ego's TTC, inf where
    unsure). `outside`: the least such x of vehicles not in the table (TTC counts a
    vehicle only if none of those hides it); none when the table holds every vehicle.

    The quantities of rtaa.model.reachable and rtaa.monitor.admissible, in fewer
    operations (an SX ``if_else`` evaluates both branches and four more): full
    braking / acceleration lasts min(tau, bounded time, time to a standstill / to
    v_cap), a band test compares a vehicle's distance to the nearer band centre,
    and "not on a collision course" is a positive time over +0. The same values in
    exact arithmetic for a length, width and lateral reach ≥ 0; the ulps may differ.
    """
    successor, tau, target, decel, traffic = x.successor, x.tau, x.target, x.decel, x.traffic
    p = KernelParameters.of(x.params)
    length, width, lane_w, lanes = p.length, p.width, p.lane_width, p.lanes
    ox, oy, v, cap = traffic[:, _X], traffic[:, _Y], traffic[:, _V], traffic[:, _CAP]
    ex, ey, ev = successor[0], successor[1], successor[3]

    # The reachable sets: bounded for tb = min(tau, bounded time), then moving at the
    # observed vx; the lower ones at the progress share c of the speed.
    tb = ca.fmin(tau, p.bounded_time)
    drift = traffic[:, _VX] * (tau - tb)
    v_end = ca.fmax(v - p.max_braking * tb, 0)
    lateral = p.lateral_control_speed
    ratio = ca.if_else(v_end > lateral, lateral / ca.fmax(v_end, 1e-12), 1)
    course = ca.if_else(lateral > 0, ca.sqrt(1 - ratio**2), traffic[:, _OBSERVED])
    braking = ca.fmin(tb, traffic[:, _T_STOP])
    x_low = ox + course * (v * braking - 0.5 * p.max_braking * braking**2) + drift
    accelerating = ca.fmin(tb, traffic[:, _T_CAP])
    x_high = ox + (v * accelerating + 0.5 * p.max_acceleration * accelerating**2
                   + cap * (tb - accelerating)) + drift
    reach = p.lateral_offset + p.lateral_speed * tb
    speed_low = course * v_end

    # TTC's sets: these, or the observed motion (rtaa.model.reachable.NOMINAL: the lower
    # end at the observed course vx / v, the upper at the speed, no lateral reach).
    observed = p.observed_ttc > 0
    t_low = ca.if_else(observed, ox + traffic[:, _OBSERVED] * v * tau, x_low)
    t_high = ca.if_else(observed, ox + v * tau, x_high)
    t_speed = ca.if_else(observed, traffic[:, _OBSERVED] * v, speed_low)
    t_reach = ca.if_else(observed, 0, reach)

    # The worst cases. ahead > 0: surely ahead of the ego; behind ≥ 0: surely not ahead.
    ahead, behind = x_low - ex, ex - x_high
    # A follower in the ego's lane answers for its distance while the ego brakes no
    # harder than the traffic bound (RSS's front vehicle); a harder brake is the ego's.
    exempt = ca.logic_and(ca.logic_and(traffic[:, _EXEMPT], behind >= 0), decel <= p.max_braking)
    dx = ca.fmax(ca.fmax(ahead, behind) - length, 0) + ca.if_else(exempt, math.inf, 0)
    dy = ca.fmax(ca.fabs(oy - ey) - (reach + width), 0)
    gap = ca.sqrt(ca.mmin(dx**2 + dy**2))
    lane = lane_of(ey, lane_w, lanes)
    # The bands of the ego's lane and of the target lane (the same band when not changing):
    # a box meets one when its centre is nearer than band + reach, lies inside one when
    # nearer than band − reach.
    band = lane_w / 2 + width / 2
    centre = ca.fmin(ca.fabs(oy - lane * lane_w), ca.fabs(oy - target * lane_w))
    counts = centre < band + reach
    leader = ca.logic_and(counts, behind < 0)
    # TTC, on its sets.
    t_ahead = t_low - ex
    t_counts = centre < band + t_reach
    unsure = ca.logic_or(centre >= band - t_reach, t_ahead <= 0)
    sure_x = t_high + ca.if_else(unsure, math.inf, 0)
    nearest = _others_minimum(ca.vertsplit(sure_x))
    if outside is not None:
        nearest = [ca.fmin(n, outside) for n in nearest]
    nearest_other = ca.vertcat(*nearest)
    closing = ev - t_speed
    t_leader = ca.logic_and(t_counts, ex - t_high < 0)
    can = ca.logic_and(t_leader, ca.fmax(t_low, ex) <= nearest_other)
    on_course = ca.logic_and(can, closing > 0)
    # (max(x_low, ex) − ex − length)⁺ = (ahead − length)⁺ over the closing speed on a
    # collision course; otherwise 1 / +0 = inf.
    times = ca.fmax(t_ahead - length, ca.logic_not(on_course)) / ca.if_else(on_course, closing, 0)
    ttc = ca.mmin(times)
    margin = _road_margin(ey, p)
    # RSS's safe distance to every vehicle that can lead (rtaa.model.rss, the ego's
    # response: no acceleration during rho, then its tracking law's stop).
    d_min = rss_distance(ev, speed_low, p.response_time, 0.0, math.inf, p.max_braking, ca)
    spare = ca.if_else(leader, ahead - length - d_min, math.inf)
    # A cut-in leaves every vehicle behind it in a lane it drives into its RSS distance.
    speed_high = v + p.max_acceleration * accelerating
    cut = ca.logic_and(ca.logic_and(traffic[:, _CUT_IN], counts), behind >= 0)
    rear = ca.if_else(cut, behind - length - _rear_distance(speed_high, ca.fmax(ev, 0), p),
                      math.inf)
    spare = ca.fmin(spare, rear)
    safe = ca.if_else(p.safe_distance > 0, ca.mmin(spare), math.inf)
    return gap, ttc, margin, lane, safe, sure_x


def _road_margin(ey: ca.SX, p: KernelParameters[ca.SX]) -> ca.SX:
    """The ego's distance from the nearer road edge at lateral position `ey`."""
    edge = p.lane_width / 2 - p.width / 2
    return ca.fmin(ey + edge, (p.lanes - 1) * p.lane_width + edge - ey)


def _verdict(gap: _Symbolic, ttc: _Symbolic, margin: _Symbolic, safe: _Symbolic,
             params: _Symbolic) -> tuple[_Symbolic, _Symbolic]:
    """(violated predicate: 0 none, 1 gap, 2 ttc, 3 road margin, 4 safe distance; its
    value), the first in that order; "not (value >= limit)", so that a NaN counts as
    violated."""
    p = KernelParameters.of(params)
    bad = [ca.logic_not(gap >= p.gap), ca.logic_not(ttc >= p.ttc),
           ca.logic_not(margin >= p.road_margin), ca.logic_not(safe >= 0)]
    code = ca.if_else(bad[0], 1, ca.if_else(bad[1], 2, ca.if_else(bad[2], 3,
                      ca.if_else(bad[3], 4, 0))))
    value = ca.if_else(bad[0], gap, ca.if_else(bad[1], ttc, ca.if_else(bad[2], margin, safe)))
    return code, value


def _platform_step(slots: int, judged: bool = True) -> ca.Function:
    """S_p at one frame: (state[5], tau, target lane, ego deceleration, traffic[slots×9],
    params)
    → [gap, ttc, road margin, lane, violated predicate (0 none, 1 gap, 2 ttc, 3 margin,
    4 safe distance), its value] (`_platform_values`, `_verdict`); without `judged`,
    only the first four."""
    x = _PlatformSymbols(slots)
    gap, ttc, margin, lane, safe, _ = _platform_values(x)
    if not judged:
        return ca.Function(
            "platform_values", x.inputs(), [ca.cse(ca.vertcat(gap, ttc, margin, lane))]
        )
    code, value = _verdict(gap, ttc, margin, safe, x.params)
    return ca.Function(
        "platform_step", x.inputs(), [ca.cse(ca.vertcat(gap, ttc, margin, lane, code, value))]
    )


def _block_hiders() -> ca.Function:
    """(state[5], tau, target, decel, traffic[SLOT_BLOCK×9], params) → the least x at
    which a vehicle of the block surely hides the vehicles behind it from the ego's TTC
    (`_platform_values`)."""
    x = _PlatformSymbols(SLOT_BLOCK)
    sure_x = _platform_values(x)[5]
    return ca.Function("block_hiders", x.inputs(), [ca.cse(ca.mmin(sure_x))])


def _block_values() -> ca.Function:
    """(state[5], tau, target, decel, traffic[SLOT_BLOCK×9], params, outside) → [gap, ttc,
    RSS spare] of the block's vehicles, `outside` the least hiding x of the others."""
    x = _PlatformSymbols(SLOT_BLOCK)
    outside = ca.SX.sym("outside")
    gap, ttc, _, _, safe, _ = _platform_values(x, outside)
    return ca.Function("block_values", [*x.inputs(), outside],
                       [ca.cse(ca.vertcat(gap, ttc, safe))])


def _block_verdict(blocks: int) -> ca.Function:
    """(state[5], the blocks' [gap, ttc, spare] as columns [3×blocks], params) → the six
    values of `_platform_step` over all the blocks' vehicles: the least gap, TTC and
    spare, and the ego's own margin and lane."""
    successor, values = ca.SX.sym("successor", 5), ca.SX.sym("values", 3, blocks)
    params = ca.SX.sym("params", _SCALARS)
    p = KernelParameters.of(params)
    # sqrt is monotone, so the least of the blocks' gaps is the gap of the least square.
    gap, ttc, safe = ca.mmin(values[0, :]), ca.mmin(values[1, :]), ca.mmin(values[2, :])
    ey = successor[1]
    margin, lane = _road_margin(ey, p), lane_of(ey, p.lane_width, p.lanes)
    code, value = _verdict(gap, ttc, margin, safe, params)
    return ca.Function("block_verdict", [successor, values, params],
                       [ca.cse(ca.vertcat(gap, ttc, margin, lane, code, value))])


def _all_vehicles_step(slots: int) -> ca.Function:
    """`_platform_step(slots)` block by block: (state[5], tau, target, decel, the table's
    blocks of SLOT_BLOCK rows ..., params) → the same six values, computed by two small
    functions per block (each vehicle's TTC needs the least hiding x of all the others:
    the blocks' own, then every other block's) instead of one function as large as the
    table. The same values: each is a minimum, or a test against one, over the same
    vehicles."""
    blocks = slots // SLOT_BLOCK
    successor = ca.MX.sym("successor", 5)
    tau, target, decel = ca.MX.sym("tau"), ca.MX.sym("target"), ca.MX.sym("decel")
    tables = [ca.MX.sym(f"block_{b}", SLOT_BLOCK, _COLUMNS) for b in range(blocks)]
    params = ca.MX.sym("params", _SCALARS)
    hiders, block_values = _block_hiders(), _block_values()
    least = [hiders(successor, tau, target, decel, table, params) for table in tables]
    values = [block_values(successor, tau, target, decel, table, params, outside)
              for table, outside in zip(tables, _others_minimum(least), strict=True)]
    verdict = _block_verdict(blocks)(successor, ca.horzcat(*values), params)
    return ca.Function("all_vehicles_step", [successor, tau, target, decel, *tables, params],
                       [verdict])


_SLACK = 1e-3
"""m: how much further than a threshold a bound must keep a vehicle before the vehicle
is left out of S_p (`_relevant`); far above the rounding of the quantities bounded."""

COMPACT_SLOTS = (1, 2, 4)
"""The frames are checked against the relevant vehicles (`_relevant`) alone, in a table
of the first of these sizes that holds them all; against every vehicle when none does."""


# The ego's ranges over the predicted frames, as `_relevant` reads them.
(_X_LOW, _X_HIGH, _Y_LOW, _Y_HIGH, _FASTEST, _LANE_LOW, _LANE_HIGH) = range(7)
_RANGES = 7


def _ego_ranges(frames: ca.MX, lanes: ca.MX, params: ca.MX) -> ca.MX:
    """[lowest x, highest x, lowest y, highest y, highest speed (≥ 0), lowest lane,
    highest lane] of the ego over `frames`, lanes counting the target lanes `lanes`."""
    p = KernelParameters.of(params)
    lane_w, road_lanes = p.lane_width, p.lanes
    y_low, y_high = ca.mmin(frames[1, :]), ca.mmax(frames[1, :])
    return ca.vertcat(
        ca.mmin(frames[0, :]), ca.mmax(frames[0, :]), y_low, y_high,
        ca.fmax(ca.mmax(frames[3, :]), 0),
        ca.fmin(lane_of(y_low, lane_w, road_lanes), ca.mmin(lanes)),
        ca.fmax(lane_of(y_high, lane_w, road_lanes), ca.mmax(lanes)),
    )


def _relevant(horizon_time: float) -> ca.Function:
    """Whether one vehicle can make S_p fail at some frame: (row[9] of the traffic
    table, the ego's ranges[7] (`_ego_ranges`), params) → 1 or 0.

    Over the horizon the vehicle stays within x ∈ [x, x + max(v_cap, vx)·τ_max] and
    its largest lateral reach of y. It is left out when, at every frame, its gap
    stays ≥ the limit and it cannot lead the ego within reach: it is never ahead of
    the ego, or never nearer than max(TTC limit, ρ)·(the ego's highest speed) beyond
    it, or outside the bands of the lanes the ego drives in and toward. Its TTC is then
    ≥ the limit and its RSS spare ≥ 0 (d_min ≤ ρ·v for the ego's response), and so is
    the TTC of every vehicle it could hide (those lie further ahead): S_p's verdict,
    and the violated value, are those of the relevant vehicles alone (`_SLACK` to spare).
    A vehicle a cut-in owes its RSS distance (`_CUT_IN`) in those bands is also relevant
    unless it stays further behind than that distance at its fastest speed behind an ego
    at a standstill, the largest it can be.
    """
    row = ca.SX.sym("row", _COLUMNS)
    ego = ca.SX.sym("ego", _RANGES)
    params = ca.SX.sym("params", _SCALARS)
    p = KernelParameters.of(params)
    e = [ego[i] for i in range(_RANGES)]
    length, width, lane_w = p.length, p.width, p.lane_width
    reach = p.lateral_offset + p.lateral_speed * ca.fmin(horizon_time, p.bounded_time)
    ox, oy = row[_X], row[_Y]
    furthest = ox + ca.fmax(row[_CAP], row[_VX]) * horizon_time
    # The gap: the distance between the two ranges bounds it from below.
    dx = ca.fmax(ca.fmax(ox - e[_X_HIGH], e[_X_LOW] - furthest) - length, 0)
    dy = ca.fmax(ca.fmax(oy - e[_Y_HIGH], e[_Y_LOW] - oy) - (reach + width), 0)
    near = dx**2 + dy**2 < (p.gap + _SLACK) ** 2
    # A leader (TTC, safe distance): in a band of the lanes the ego drives in or toward.
    side = ca.fmax(ca.fmax(e[_LANE_LOW] * lane_w - oy, oy - e[_LANE_HIGH] * lane_w), 0)
    in_band = side < lane_w / 2 + width / 2 + reach + _SLACK
    within = ca.fmax(p.ttc, p.response_time) * e[_FASTEST] + _SLACK
    ahead = ca.logic_and(furthest > e[_X_LOW] - _SLACK, ox - e[_X_HIGH] - length < within)
    relevant = ca.logic_or(near, ca.logic_and(in_band, ahead))
    # A vehicle behind a cut-in: its RSS distance is at most the one at its fastest speed
    # behind an ego at a standstill.
    room = _rear_distance(ca.fmax(row[_CAP], row[_VX]), 0, p) + _SLACK
    behind = ca.logic_and(row[_CUT_IN] > 0, e[_X_LOW] - furthest - length < room)
    relevant = ca.logic_or(relevant, ca.logic_and(in_band, behind))
    return ca.Function("relevant", [row, ego, params], [ca.cse(relevant)])


def _chosen_slot(few: int) -> ca.Function:
    """One step of choosing the relevant slots: (chosen[few + 1], relevant, slot) →
    chosen[few + 1], where `chosen` holds the first `few` relevant slots so far, then
    how many slots were relevant so far."""
    chosen, relevant, slot = ca.SX.sym("chosen", few + 1), ca.SX.sym("relevant"), ca.SX.sym("slot")
    place = chosen[few]
    index = [ca.if_else(ca.logic_and(relevant, place == r), slot, chosen[r]) for r in range(few)]
    return ca.Function("chosen_slot", [chosen, relevant, slot],
                       [ca.vertcat(*index, place + relevant)])


def _parked_row(params: ca.MX) -> ca.MX:
    """The traffic table's row of a parked vehicle (`_PARKED`), as `_traffic` makes it."""
    p = KernelParameters.of(params)
    cap = ca.fmax(0, p.speed_limit)
    row = [ca.MX(0)] * _COLUMNS
    row[_X], row[_CAP], row[_OBSERVED] = ca.MX(_PARKED), cap, ca.MX(1)
    row[_T_CAP] = cap / ca.fmax(p.max_acceleration, 1e-12)
    return ca.horzcat(*row)


def _relevant_table(traffic: ca.MX, ranges: ca.MX, params: ca.MX, horizon_time: float,
                    few: int) -> tuple[ca.MX, ca.MX]:
    """(table[few×9], count): the rows of the first `few` relevant vehicles
    (`_relevant`), parked rows after them, and how many vehicles are relevant."""
    slots = traffic.shape[0]
    relevant = _relevant(horizon_time).map("relevance", "serial", slots, [1, 2], [])
    flags = relevant(traffic.T, ranges, params)
    # The chosen slots, `slots` (a parked row) where fewer are relevant.
    along = _chosen_slot(few).mapaccum("chosen_slots", slots)
    chosen = along(ca.vertcat(ca.DM.ones(few, 1) * slots, 0), flags,
                   ca.DM(range(slots)).T)[:, slots - 1]
    index, count = chosen[:few], chosen[few]
    table = ca.vec(ca.vertcat(traffic, _parked_row(params)))
    offsets = ca.DM([[(slots + 1) * c for c in range(_COLUMNS)]])
    return ca.reshape(table[ca.repmat(index, 1, _COLUMNS) + ca.repmat(offsets, few, 1)],
                      few, _COLUMNS), count


def _first_violation(codes: ca.MX, values: ca.MX, frames_per_step: int) -> list[ca.MX]:
    """[k of the first violated frame (0: none), its predicate, its value] of the
    frames' codes[1×n] and values[1×n] (a search loop in the generated code)."""
    n_frames = codes.shape[1]
    first = ca.find(codes)  # n when no code is nonzero
    found = first < n_frames
    at = ca.fmin(first, n_frames - 1)
    return [ca.if_else(found, ca.floor(first / frames_per_step) + 1, 0),
            ca.if_else(found, codes[at], 0), ca.if_else(found, values[at], 0)]


def _held(regions: int) -> ca.Function:
    """Which region atoms hold at one state: (state[5], geometry[2 + 6·regions] = lane
    width, lanes, then the regions' rows of the parameters) → held[regions] (1 or 0)."""
    state = ca.SX.sym("state", 5)
    geometry = ca.SX.sym("geometry", 2 + _REGION * regions)
    x, y = state[0], state[1]
    lane = lane_of(y, geometry[0], geometry[1])
    held = []
    for r in range(regions):
        region = RegionRow.of(geometry, 2 + _REGION * r)
        at = ca.logic_and(lane >= region.low, lane <= region.high)
        overlaps = ca.logic_and(y - region.half_width < region.high,
                                y + region.half_width > region.low)
        lateral = ca.if_else(region.kind == AT, at, overlaps)
        held.append(ca.logic_and(ca.logic_and(x >= region.start, x <= region.end), lateral))
    return ca.Function("held", [state, geometry], [ca.cse(ca.vertcat(*held))])


def _first_entries(frames_per_step: int, regions: int) -> ca.Function:
    """Region entries in one period: (the atoms held at the state the period starts from
    [regions], those held at its frames [regions×F]) → (the first frame per region at
    which the ego enters it, where it holds and did not at the state before [regions],
    the earliest of them); F means none. The period's last frame is the successor
    itself, which the automaton reads anyway."""
    before = ca.SX.sym("before", regions)
    held = ca.SX.sym("held", regions, frames_per_step)
    entries = []
    for r in range(regions):
        entry = ca.SX(frames_per_step)
        for f in range(frames_per_step - 2, -1, -1):
            previous = before[r] if f == 0 else held[r, f - 1]
            entry = ca.if_else(ca.logic_and(held[r, f], ca.logic_not(previous)), f, entry)
        entries.append(entry)
    column = ca.vertcat(*entries)
    column, earliest = ca.cse([column, ca.mmin(column)])
    return ca.Function("first_entries", [before, held], [column, earliest])


def _entries(ego: ca.MX, frames: ca.MX, params: ca.MX, frames_per_step: int, regions: int
             ) -> tuple[ca.MX, ca.MX]:
    """Region entries per period, from the ego[5] and every frame [5×HF]: (events
    [regions×H], the first frame 0..F−2 of each period at which the ego enters each
    region, F when none; earliest[1×H], the earliest of them)."""
    n_frames = frames.shape[1]
    horizon = n_frames // frames_per_step
    p = KernelParameters.of(params)
    geometry = ca.vertcat(p.lane_width, p.lanes, params[_SCALARS:])
    held = _held(regions)
    at_frames = held.map("held", "serial", n_frames, [1], [])(frames, geometry)
    # Period k starts from the ego (k = 0) or from the successor x̂_{t+k}.
    before = ca.horzcat(held(ego, geometry), at_frames[:, frames_per_step - 1 : n_frames
                                                       - frames_per_step : frames_per_step])
    first = _first_entries(frames_per_step, regions).map(horizon, "serial")
    events, earliest = first(before, at_frames)
    return events, earliest


def _judged_frames(n_frames: int, tau: ca.DM, slots: int, reads: int | None) -> ca.Function:
    """S_p at every frame (`_platform_step` in a loop of the generated code):
    (frames[5×HF], lanes[1×HF], decel[1×HF], table[slots×9], relevant[few×9], params)
    → values[6×HF], against the first `reads` rows of the relevant vehicles'
    (`_relevant_table`), or against every vehicle (`reads` None): the branches of one
    switch, which runs only the one it takes."""
    frames, lanes = ca.MX.sym("frames", 5, n_frames), ca.MX.sym("lanes", 1, n_frames)
    decel, params = ca.MX.sym("decel", 1, n_frames), ca.MX.sym("params", _SCALARS)
    table = ca.MX.sym("table", slots, _COLUMNS)
    relevant = ca.MX.sym("relevant", COMPACT_SLOTS[-1], _COLUMNS)
    inputs = [frames, lanes, decel, table, relevant, params]
    if reads is None or reads == SLOT_BLOCK:
        # Block by block: every vehicle (a branch rarely taken) and a full table of relevant
        # ones run the same small code.
        source = table if reads is None else relevant
        blocks = source.shape[0] // SLOT_BLOCK
        every = _all_vehicles_step(source.shape[0]).map(
            "block_steps", "serial", n_frames, list(range(4, 5 + blocks)), [])
        tables = [source[SLOT_BLOCK * b : SLOT_BLOCK * (b + 1), :] for b in range(blocks)]
        return ca.Function(f"judged_{source.shape[0]}", inputs,
                           [every(frames, tau, lanes, decel, *tables, params)])
    step = _platform_step(reads).map("platform", "serial", n_frames, [4, 5], [])
    return ca.Function(f"judged_{reads}", inputs,
                       [step(frames, tau, lanes, decel, relevant[:reads, :], params)])


def _frame_times(speed: ca.MX, frames: ca.MX, dt: float) -> tuple[ca.DM, ca.MX]:
    """(tau[1×n], the time of each frame after the decision; decel[1×n], the ego's
    deceleration into each frame) of the predicted `frames` [5×n] from `speed` at t."""
    n_frames = frames.shape[1]
    speeds = frames[3, :]
    decel = (ca.horzcat(speed, speeds[:, : n_frames - 1]) - speeds) / dt
    return ca.DM(dt * np.arange(1, n_frames + 1)).T, decel


def _prediction_period(model: VehicleModel) -> ca.Function:
    """One period of the prediction from the shared model's frame Function:
    (state[5], commands[2×F]) → (the period's last state[5], frames[5×F], lanes[1×F]);
    each frame drives toward the lane the world executes: its command's lane, at most
    one lane from the lane the period starts in."""
    cfg = model.config
    frames_per_step = cfg.frames_per_step
    state, commands = ca.MX.sym("state", 5), ca.MX.sym("commands", 2, frames_per_step)
    executed, lanes = _period_commands(cfg)(state, commands)
    block = model.frame.mapaccum("period", frames_per_step)(state, executed)[0]
    return ca.Function("prediction_period", [state, commands],
                       [block[:, frames_per_step - 1], block, lanes])


def _period_commands(config: ModelConfig) -> ca.Function:
    """(the state a period starts from [5], its commands [2×F]) → (the commands the world
    executes [2×F]: each frame toward its command's lane, at most one lane from the lane
    the period starts in, at its command's speed; those lanes [1×F]). One compiled
    function where the same scalar steps as MX nodes would be a few dozen."""
    state = ca.SX.sym("state", 5)
    commands = ca.SX.sym("commands", 2, config.frames_per_step)
    lanes = _executable_lane(state[1], commands[0, :], config)
    return ca.Function("period_commands", [state, commands],
                       [ca.vertcat(lanes, commands[1, :]), lanes])


def _build(model: VehicleModel, horizon: int, slots: int, regions: int, exact_values: bool
           ) -> ca.Function:
    """The kernel Function: (head[8], commands[2×HF], others[slots×5], params) →
    (frames[5×HF], steps[5×H], events[regions×H], summary[4]); `head` is the ego[5],
    then 1 and the command (lane, speed) held at every frame, or 0 to read `commands`."""
    cfg = model.config
    frames_per_step, dt = cfg.frames_per_step, cfg.frame_dt
    n_frames = horizon * frames_per_step
    head = ca.MX.sym("head", _HEAD)
    ego = head[:5]
    per_frame = ca.MX.sym("commands", 2, n_frames)
    commands = ca.if_else(head[5] > 0, ca.repmat(head[6:8], 1, n_frames), per_frame)
    others = ca.MX.sym("others", slots, 5)
    params = ca.MX.sym("params", _SCALARS + _REGION * regions)
    scalars = params[:_SCALARS]

    # 1. Every frame of the prediction (`_prediction_period` over the H periods).
    prediction = _prediction_period(model).mapaccum("prediction", horizon)
    _, frames, lanes_row = prediction(ego, commands)

    # 2. S_p at every frame (TTC also counts the band of the lane each frame drives
    # to); the vehicles' table and params are shared by the H·F calls.
    traffic = _traffic(others, ego, scalars)
    tau, decel = _frame_times(ego[3], frames, dt)
    ranges = _ego_ranges(frames, lanes_row, scalars)
    few, count = _relevant_table(traffic, ranges, scalars, n_frames * dt, COMPACT_SLOTS[-1])
    sizes = [size for size in COMPACT_SLOTS if size < slots]
    judged = ca.Function.conditional(
        "judged", [_judged_frames(n_frames, tau, slots, size) for size in sizes],
        _judged_frames(n_frames, tau, slots, None))
    branch = sum((count > size for size in sizes), ca.MX(0))
    values = judged(branch, frames, lanes_row, decel, traffic, few, scalars)
    first = _first_violation(values[4, :], values[5, :], frames_per_step)
    at = ca.Slice(frames_per_step - 1, n_frames, frames_per_step)
    at_successors = values[:4, at]
    if exact_values:
        exact = _platform_step(slots, judged=False).map("successor_values", "serial", horizon,
                                                         [4, 5], [])
        at_successors = exact(frames[:, at], tau[:, at], lanes_row[:, at], decel[:, at],
                              traffic, scalars)

    # 3. Entries into region atoms strictly between two successors; the map hands
    # period k its F columns of `frames`.
    events, earliest = _entries(ego, frames, params, frames_per_step, regions)

    # 4. NaN/inf anywhere in ego, command or others makes the sum non-finite (CasADi
    # would simplify 0·sum to 0, so the caller tests the sum itself).
    checksum = ca.sum1(ego) + ca.sum2(ca.sum1(commands)) + ca.sum1(ca.sum2(others))
    steps = ca.vertcat(at_successors, earliest)
    summary = ca.vertcat(first[0], first[1], checksum, first[2])
    name = f"admissibility_{horizon}_{slots}_{regions}"
    return ca.Function(
        name, [head, per_frame, others, params], [frames, steps, events, summary],
        ["head", "commands", "others", "params"], ["frames", "steps", "events", "summary"],
    )


def _with_mission(kernel: ca.Function, mission_sm: ca.Function) -> ca.Function:
    """`kernel` and S_m on its outputs (`rtaa.monitor.mission_kernel.mission_function`)
    as one Function: its `head` goes on with (t0, locations[n], registers[n]), and S_m's
    summary[2] is a fifth output."""
    n = mission_sm.size1_in(4)
    head = ca.MX.sym("head", _HEAD + 1 + 2 * n)
    rest = [ca.MX.sym(kernel.name_in(i), kernel.sparsity_in(i)) for i in range(1, 4)]
    frames, steps, events, summary = kernel(head[:_HEAD], *rest)
    z = [head[_HEAD], head[_HEAD + 1 : _HEAD + 1 + n], head[_HEAD + 1 + n :]]
    return ca.Function(
        kernel.name().replace("admissibility", "decision"), [head, *rest],
        [frames, steps, events, summary, mission_sm(frames, steps, events, *z)],
        ["head", *kernel.name_in()[1:]], [*kernel.name_out(), "mission_summary"],
    )


def _blocks(count: int, block: int) -> int:
    return max(block, -(-count // block) * block)


def region_slots(mission: Mission) -> int:
    """How many region atoms the kernel of `mission` holds (its `events`' columns)."""
    return _blocks(len(region_atoms(mission)), 4)


class AdmissibilityKernel:
    """Prediction and S_p of per-frame commands over H successors, on preallocated buffers.

    `load` copies an input and a held command into the buffers (`load_plan`: a
    command per frame), `run` runs the compiled Function and returns its summaries
    (`evaluate`: the same, returning nothing); the results are views of the output
    buffers (`frames`, `successors`, `steps`, `events`, `summary`), overwritten by
    the next call. `decide` loads and runs in one call. Compiled, the call is the
    library's own thin path (`rtaa.model.direct`), not CasADi's call machinery.
    """

    def __init__(
        self,
        mission: Mission,
        horizon: int,
        vehicles: int,
        bounds: TrafficBounds | None = None,
        jit: bool = True,
        exact_values: bool = True,
        mission_sm: ca.Function | None = None,
    ) -> None:
        self.mission = mission
        self.config = model_config(mission)
        self.horizon = horizon
        """H: successors predicted."""
        self.frames_per_step = self.config.frames_per_step
        """F: frames per decision period."""
        self.atoms = region_atoms(mission)
        """The region atoms, in the order of `events`' columns."""
        self.slots = _blocks(vehicles, SLOT_BLOCK)
        """Vehicles the kernel holds (more need a bigger kernel)."""
        regions = region_slots(mission)
        config, slots = self.config, self.slots
        self.exact_values = exact_values
        """Whether `steps` holds the successors' gap and TTC against every vehicle;
        otherwise against the relevant ones (`_relevant`), which gives them exactly
        wherever they violate a limit (what S_m reads when no rule compares them)."""
        # With S_m the Function is the mission's own (S_m's constants are its).
        key: tuple[object, ...] = ("admissibility", config, horizon, slots, regions,
                                   exact_values)

        def build() -> ca.Function:
            return _build(shared_model(config), horizon, slots, regions, exact_values)

        if mission_sm is not None:  # the mission's own, around the one shared by structure
            shared = compiled(key, build, False)
            key, build = (*key, mission), lambda: _with_mission(shared, mission_sm)
        library = compiled_library(key, build) if jit else None
        self.function = compiled(key, build, False) if library is None else library.function
        """The (compiled) `casadi.Function`."""
        n_frames = horizon * self.frames_per_step
        n = 0 if mission_sm is None else mission_sm.size1_in(4)
        # The ego, then 1 and a held command (or 0 for a plan), then S_m's z_t and time.
        self._head = np.zeros(_HEAD + (1 + 2 * n if n else 0))
        # (H·F, 2) in C order is CasADi's 2×HF matrix: frame j's command in column j.
        self._commands = np.zeros((n_frames, 2))
        self._others = np.zeros((5, self.slots))
        self._others[0, :] = _PARKED
        self._params = self._parameters(bounds or TrafficBounds(), regions)
        self.frames = np.zeros((n_frames, 5))
        """Every predicted frame, (H·F, 5) = (x, y, heading, speed, fuel used)."""
        self.successors = self.frames[self.frames_per_step - 1 :: self.frames_per_step]
        """x̂_{t+1..t+H}, (H, 5): a view of `frames`."""
        self.steps = np.zeros((horizon, 5))
        """Per successor: worst gap, worst TTC, road margin, lane, first event frame."""
        self.events = np.zeros((horizon, regions))
        """Per successor and region atom: the frame (0..F−2 within the period) at which
        the ego enters the atom, or ≥ F − 1 when it does not."""
        self.summary = np.zeros(4)
        """The k of the first frame with an S_p violation (0: none), its predicate
        (1 gap, 2 ttc, 3 road margin, 4 safe distance), the checksum (not finite iff an
        input is not finite) and the violated quantity at that frame."""
        inputs = [self._head, self._commands, self._others, self._params]
        outputs = [self.frames, self.steps, self.events, self.summary]
        self.mission_summary: npt.NDArray[np.float64] | None = None
        """S_m's (first k outside S_m or 0, 1 when the Python path must decide), when
        built with `mission_sm` (`rtaa.monitor.mission_kernel.MissionKernel` reads it)."""
        if mission_sm is not None:
            self.mission_summary = np.zeros(2)
            outputs.append(self.mission_summary)
        returned = tuple(range(3, len(outputs)))  # summary, and S_m's
        self.run: Callable[[], tuple[float, ...]]
        """Run the Function on the loaded buffers and return `summary`'s four values,
        then `mission_summary`'s two when there is one: through the library's thin call
        path (`rtaa.model.direct`) when it has one, else CasADi's buffer call."""
        self._put_head: Callable[[tuple[float, ...]], None] = self._write_head
        self._call: Callable[[tuple[float, ...], npt.NDArray[np.float64]], tuple[float, ...]]
        self._call = self._load_and_run
        if library is not None and library.entry is not None:
            # Input 0 is the head; input 2 the others, a parked vehicle in an empty slot.
            self._bound = library.entry.Bound(tuple(inputs), tuple(outputs), returned, 0, 2,
                                              (_PARKED, 0.0, 0.0, 0.0, 0.0))
            self.run = self._bound.evaluate
            self._put_head = functools.partial(self._bound.put, 0)
            self._call = self._bound.call
        else:
            self._buffer, evaluate = bind_buffers(self.function, tuple(inputs), tuple(outputs))
            results = [outputs[i] for i in returned]

            def run() -> tuple[float, ...]:
                evaluate()
                return tuple(v for result in results for v in result.tolist())

            self.run = run

    def _parameters(self, bounds: TrafficBounds, regions: int) -> npt.NDArray[np.float64]:
        m = self.mission
        car, road, limits = m.vehicle, m.road, m.platform
        scalars = KernelParameters[float](
            length=car.length, width=car.width, lane_width=road.lane_width,
            lanes=float(road.lanes), gap=gap_limit(m), ttc=limits.ttc,
            road_margin=limits.road_margin, speed_limit=road.speed_limit,
            max_acceleration=bounds.max_acceleration, max_braking=bounds.max_braking,
            lateral_speed=bounds.lateral_speed, lateral_offset=bounds.lateral_offset,
            bounded_time=bounds.bounded_time(self.config.step_duration),
            exempts_followers=float(bounds.responsible_only),
            safe_distance=float(bounds.safe_distance), response_time=self.config.gains.tau_acc,
            lateral_control_speed=bounds.lateral_control_speed,
            observed_ttc=float(bounds.observed_ttc),
            follower_distance=float(bounds.follower_distance),
            traffic_response=self.config.frame_dt,
        )
        rows = [
            RegionRow[float](atom.start, atom.end, atom.lane_low, atom.lane_high, AT, 0.0)
            if isinstance(atom, AtRegion) else
            RegionRow[float](atom.start, atom.end, atom.y_low, atom.y_high, OVERLAPS,
                             atom.half_width)
            for atom in self.atoms
        ]
        # An empty slot: its position range is empty, so it never holds.
        rows += [RegionRow[float](math.inf, -math.inf, 0.0, 0.0, AT, 0.0)] * (
            regions - len(self.atoms))
        return np.array(scalars.vector() + [v for row in rows for v in row.vector()], dtype=float)

    def load(self, inp: MonitorInput, target_lane: float, target_speed: float,
             state: MissionState | None = None) -> None:
        """Copy the ego, the command (held at every frame), the other vehicles of `inp`
        and, for S_m (`mission_summary`), z_t = `state` at `inp.time` into the buffers.

        Raises ValueError when `inp` holds more vehicles than `slots`, or when the
        other vehicles' arrays differ in length.
        """
        self._load_head(inp, (1.0, target_lane, target_speed), state)
        self._load_others(inp)

    def load_plan(self, inp: MonitorInput, commands: npt.ArrayLike,
                  state: MissionState | None = None) -> None:
        """As `load`, with a command per frame: `commands` has shape (H·F, 2), rows
        (target_lane, target_speed) for frames 0 .. H·F − 1 (`CommandPlan.per_frame`)."""
        self._commands[:] = commands
        self._load_head(inp, (0.0, 0.0, 0.0), state)
        self._load_others(inp)

    def load_mission(self, state: MissionState, t0: float) -> None:
        """z_t = `state` at time `t0` alone into the buffers, for S_m."""
        self._head[_HEAD:] = (t0, *state.locations, *state.registers)

    def _load_head(self, inp: MonitorInput, command: tuple[float, float, float],
                   state: MissionState | None) -> None:
        # One write: inside an episode every numpy call starts cold.
        self._put_head(self._head_values(inp, command, state))

    def _head_values(self, inp: MonitorInput, command: tuple[float, float, float],
                     state: MissionState | None) -> tuple[float, ...]:
        """The head buffer's numbers: the ego, the held-command flag and command, then,
        for S_m, the time and z_t = `state`."""
        values: tuple[float, ...] = (inp.x, inp.y, inp.heading, inp.speed, inp.fuel, *command)
        if state is None or self.mission_summary is None:
            return values
        values = (*values, inp.time, *state.locations, *state.registers)
        if len(values) != len(self._head):
            raise ValueError("the mission state's components are not this mission's")
        return values

    def _write_head(self, values: tuple[float, ...]) -> None:
        """The first numbers of the head buffer (the thin call path's ``put`` when there
        is one, without numpy's conversion of a sequence)."""
        self._head[: len(values)] = values

    def _load_others(self, inp: MonitorInput) -> None:
        self._write_others(self._table(inp))

    def _table(self, inp: MonitorInput) -> npt.NDArray[np.float64]:
        table = inp.others.table
        if table is None:
            raise ConfigError("the other vehicles' arrays differ in length")
        if table.shape[1] > self.slots:
            raise ConfigError(
                f"{table.shape[1]} other vehicles, but the kernel has {self.slots} slots")
        return table

    def _write_others(self, table: npt.NDArray[np.float64]) -> None:
        n, others = table.shape[1], self._others
        others[:, :n] = table  # the kernel's rows are the table's: x, y, vx, speed, heading
        others[:, n:] = 0.0
        others[0, n:] = _PARKED

    def _load_and_run(self, head: tuple[float, ...], table: npt.NDArray[np.float64]
                      ) -> tuple[float, ...]:
        self._put_head(head)
        self._write_others(table)
        return self.run()

    def decide(self, inp: MonitorInput, target_lane: float, target_speed: float,
               state: MissionState | None = None) -> tuple[float, ...]:
        """`load` and `run` in one call: the thin path's ``call`` (head, others and the
        evaluation in C) when there is one. Raises as `load` does."""
        head = self._head_values(inp, (1.0, target_lane, target_speed), state)
        return self._call(head, self._table(inp))

    def evaluate(self) -> None:
        """Run the Function on the loaded buffers (`run`, its values left in the outputs)."""
        self.run()

    def least_work(self) -> ca.Function:
        """The least any of this kernel's decisions computes, for the floor that
        `bench/monitor_cost.py --floor` measures: the prediction of a held command and S_p
        at every frame against one vehicle, the others' first (the most common case
        is one relevant vehicle), with no choice of vehicles, region entries or S_m:
        (head[8] as the kernel's, others[slots×5]) → the first violated frame's k plus its
        value."""
        cfg = self.config
        frames_per_step, dt = cfg.frames_per_step, cfg.frame_dt
        n_frames = self.horizon * frames_per_step
        head, others = ca.MX.sym("head", _HEAD), ca.MX.sym("others", self.slots, 5)
        scalars = ca.MX(ca.DM(self._params[:_SCALARS]))
        commands = ca.repmat(head[6:8], 1, n_frames)
        prediction = _prediction_period(shared_model(cfg)).mapaccum("prediction", self.horizon)
        _, frames, lanes_row = prediction(head[:5], commands)
        traffic = _traffic(others[:1, :], head[:5], scalars)
        tau, decel = _frame_times(head[3], frames, dt)
        step = _platform_step(1).map("platform", "serial", n_frames, [4, 5], [])
        values = step(frames, tau, lanes_row, decel, traffic, scalars)
        first = _first_violation(values[4, :], values[5, :], frames_per_step)
        return ca.Function("least_work", [head, others], [first[0] + first[2]])
