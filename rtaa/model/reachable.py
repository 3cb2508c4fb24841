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

- **progress while changing lanes** — the bounds act on the speed along the
  heading (`OtherVehicles.speed`), but a vehicle changing lanes advances in x at
  its speed times the cosine of its course. highway-env's lateral controller
  commands at most a lane width / TAU_LATERAL (4 m / 0.6 s ≈ 6.7 m/s) sideways,
  and the slip angle adds to the course while the vehicle turns: with
  s = 8 m/s (`lateral_control_speed`, held to 520 sampled rollouts with lane
  changes at MOBIL's fastest and braking at the limit in
  tests/test_monitor_reachable.py) the x-progress is at least
  c·speed with c = √(1 − (s / v_end)²)⁺, v_end the lowest speed the bounds
  allow by then (`progress_share`); upward the speed itself bounds it;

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

**The responsibility-aware model** (`TRAFFIC_MODELS["rss"]`, the default) is
Responsibility-Sensitive Safety (Shalev-Shwartz, Shammah, Shashua 2017) applied
to the successor-safe check. Its assumptions, each checked against highway-env
1.12's IDM/MOBIL vehicles in tests/test_monitor_reachable.py:

1. *Longitudinal bounds over the committed period.* Until the next decision
   (τ ≤ Δ, one decision period: `bounded_periods = 1`) every vehicle brakes by
   at most b = 6 m/s² and accelerates by at most a_max = 3 m/s², as above.
2. *Lane keeping, or the lane changer is responsible.* A vehicle keeps its
   lateral position unless it changes lanes (lateral reach 0); a vehicle that
   moves toward the ego is the one cutting in, responsible for the gap it
   leaves (RSS's cut-in rule). highway-env's MOBIL only changes lanes when the
   new follower keeps a safe braking margin, which is that rule.
3. *Followers in the ego's own lane are responsible for their distance, while
   they have it* — and while the ego brakes no harder than b (RSS lets the front
   vehicle brake by at most b_max; `ReachableSets.braked_by`). A vehicle behind
   the ego, in the lane the ego occupies at the decision instant and at least its
   RSS safe distance behind it then (`follower_distance`: RSS Definition 1 with the
   follower as the rear vehicle, responding within one simulation frame as
   highway-env's IDM does, accelerating by at most a_max meanwhile, then braking
   at b, behind an ego braking by at most b), is not bounded
   (`responsible_only`); at a frame where the ego decelerates harder than b it
   is. A follower without that distance may be there because the ego cut in,
   which one state cannot tell: it is bounded like any other vehicle. Followers
   in any other lane always are: if the ego moves into their lane, it is the one
   cutting in (7).
4. *TTC at the observed motion* (`observed_ttc`): TTC is the closing rate the
   ego commands, judged against each vehicle at its observed velocity; a
   leader's braking within the bounds is what the safe distance answers for.
5. *Proper response.* At every predicted frame the ego keeps RSS's safe
   longitudinal distance (`rtaa.model.rss`) to every vehicle that can be ahead
   of it in its lane or target lane (`safe_distance`): braking to a standstill
   with the world's tracking law (exactly τ_acc·v, `rss.ego_response`) stops it
   behind a leader that brakes at b from where its set puts it.
6. *Beyond the committed period* each set moves at the vehicle's observed
   speed from where it stood at τ = Δ (speeds kept as they were then): a
   prediction, not a bound. The monitor decides again at τ = Δ, with the
   vehicles as they then are.
7. *A cut-in leaves the new follower its distance* (`follower_distance`, RSS's
   cut-in rule). At every predicted frame the ego keeps that RSS distance to every
   vehicle surely behind it whose lane, at the decision instant, is not the ego's
   and whose band the frame is in or drives toward, taken at its highest speed.
   A vehicle at the ego's speed needs about 2 m (20 m/s, 15 Hz), far less than
   IDM's own headway: lane keeping and ordinary lane changes are untouched. Before
   3's condition and 7, bench/monitor_soundness.py found a false accept on unseen
   seeds (H = 1: a cut-in in front of a much faster car survives its own period,
   and the car was then an exempt follower).

Under 1–5 and 7, "accepted" implies: over the period the ego commits to, the ego
causes no collision and keeps the gap and road margin at every frame against
every behaviour of traffic within the bounds — collisions and gaps that a
follower in its lane at its safe distance or a vehicle cutting in causes
excepted — and the TTC against the traffic's observed motion; at every frame
braking in lane avoids every collision the ego would be responsible for,
whatever the traffic then does within the bounds; and every vehicle behind it in
a lane it enters can still stop behind it by braking at b. Successors 2..H are checked against the
prediction of 6. Not covered: crashed vehicles and
reversing (as above), and vehicles outside the bounds (pass other bounds).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from rtaa.errors import ConfigError, UnknownName
from rtaa.model.platform import lane_index
from rtaa.model.rss import RssParams, ego_response, safe_longitudinal_distance
from rtaa.model.state import OtherVehicles

__all__ = [
    "DEFAULT_TRAFFIC",
    "NOMINAL",
    "TRAFFIC_MODELS",
    "ReachableSets",
    "TrafficBounds",
    "predicted_sets",
    "progress_share",
    "reachable_sets",
    "traffic_bounds",
    "ttc_sets",
]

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
    lateral_control_speed: float = 8.0
    """s: the largest sideways speed of a lane change, m/s, which slows the x-progress
    to √(v² − s²): the lateral controller commands at most a 4 m lane over TAU_LATERAL
    (6.7 m/s), and the bicycle's slip angle adds to the course while it turns."""
    bounded_periods: int | None = None
    """Decision periods over which the bounds hold (None: the whole horizon); beyond
    them each set moves at the vehicle's observed speed (a prediction)."""
    responsible_only: bool = False
    """Leave out the followers in the ego's own lane (they keep their distance)."""
    safe_distance: bool = False
    """Also require RSS's safe longitudinal distance to every possible leader."""
    observed_ttc: bool = False
    """Judge TTC against the vehicles' observed motion (constant velocity, `NOMINAL`)
    rather than these bounds: TTC measures the closing rate the ego commands, and a
    leader's braking within the bounds is the safe distance's to answer."""
    follower_distance: bool = False
    """RSS's rear-vehicle rule both ways: a follower in the ego's lane is exempt only
    while it has its safe distance behind the ego (RSS Definition 1 with the follower as
    the rear vehicle: one simulation frame to respond, `max_acceleration` during it,
    then braking at `max_braking`, behind the ego braking at most `max_braking`); and
    the ego leaves that distance to every vehicle behind it in a lane it drives into
    (the cut-in's responsibility)."""

    def __post_init__(self) -> None:
        for name in ("max_acceleration", "max_braking", "lateral_speed", "lateral_offset",
                     "lateral_control_speed"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ConfigError(f"traffic bound {name} must be finite and ≥ 0, found {value}")
        periods = self.bounded_periods
        if periods is not None and not (isinstance(periods, int) and periods >= 1):
            raise ConfigError(f"bounded_periods must be None or an integer ≥ 1, found {periods!r}")
        if self.safe_distance and not self.max_braking > 0:
            raise ConfigError("safe_distance needs a max_braking > 0 (RSS's b_max)")

    def ego_response(self, tau_acc: float) -> RssParams | None:
        """RSS parameters of the ego's proper response behind this traffic (its
        tracking law's time constant `tau_acc`, s); None without `safe_distance`."""
        return ego_response(tau_acc, self.max_braking) if self.safe_distance else None

    def rear_response(self, frame_dt: float) -> RssParams | None:
        """RSS parameters of a traffic vehicle as the rear one (`follower_distance`): it
        responds within one simulation frame of `frame_dt` s, accelerating by at most
        `max_acceleration` meanwhile, then brakes at `max_braking`, behind a front
        vehicle braking at most `max_braking`; None without `follower_distance`."""
        if not self.follower_distance:
            return None
        return RssParams(frame_dt, self.max_acceleration, self.max_braking, self.max_braking)

    def bounded_time(self, period: float) -> float:
        """How long (s) the bounds hold for decision periods of `period` s (inf: always)."""
        return math.inf if self.bounded_periods is None else self.bounded_periods * period

    def lateral_reach(self, tau: npt.ArrayLike) -> Array:
        """r(τ): how far a vehicle can move sideways in τ s, m."""
        return self.lateral_offset + self.lateral_speed * np.asarray(tau, dtype=float)


NOMINAL = TrafficBounds(0.0, 0.0, 0.0, 0.0, 0.0)
"""Constant velocity in the lane: every bound 0."""

TRAFFIC_MODELS: dict[str, TrafficBounds] = {
    "rss": TrafficBounds(
        lateral_speed=0.0, lateral_offset=0.0, bounded_periods=1, responsible_only=True,
        safe_distance=True, observed_ttc=True, follower_distance=True,
    ),
    "highway-env": TrafficBounds(),
    "nominal": NOMINAL,
}
"""Named traffic models: ``"rss"`` (responsibility-aware, the default),
``"highway-env"`` (every vehicle's worst case over the whole horizon: sound for
its IDM/MOBIL traffic) and ``"nominal"`` (constant velocity in the lane: not sound)."""

DEFAULT_TRAFFIC = "rss"
"""The traffic model a monitor uses when none is named."""


def traffic_bounds(model: TrafficBounds | str | None) -> TrafficBounds:
    """`model` itself, the named one of `TRAFFIC_MODELS`, or the default for None."""
    if model is None:
        return TRAFFIC_MODELS[DEFAULT_TRAFFIC]
    if isinstance(model, TrafficBounds):
        return model
    try:
        return TRAFFIC_MODELS[model]
    except KeyError:
        raise UnknownName("traffic model", model, sorted(TRAFFIC_MODELS), "known") from None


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
    exempt: npt.NDArray[np.bool_] | None = None
    """Per vehicle (shape (1, M) or, per instant, (K, M); bool): a follower the ego is
    not responsible for — left out wherever its set lies surely behind the ego. None:
    none is."""
    cut_in: npt.NDArray[np.bool_] | None = None
    """Per vehicle (shape (1, M); bool), with `TrafficBounds.follower_distance`: in a lane
    other than the ego's at the decision instant, so that the ego driving into its band
    cuts in, and owes it its RSS distance wherever it is surely behind (`rear`)."""
    rear: RssParams | None = None
    """The traffic's RSS parameters as the rear vehicle (`TrafficBounds.rear_response`)."""

    @classmethod
    def exact(cls, others: OtherVehicles) -> ReachableSets:
        """The degenerate sets of vehicles seen exactly (K = 1): now, not predicted."""
        x, y, v = (np.asarray(a, dtype=float)[None, :] for a in (others.x, others.y, others.vx))
        return cls(x, x, y, y, v, v)

    def at(self, k: int) -> ReachableSets:
        """The sets at instant index `k` alone (K = 1)."""
        return self.during(k, k + 1)

    def during(self, start: int, stop: int) -> ReachableSets:
        """The sets at instant indices start .. stop − 1."""
        part = slice(start, stop)
        exempt = self.exempt
        if exempt is not None and exempt.shape[0] > 1:
            exempt = exempt[part]
        return ReachableSets(
            self.x_low[part], self.x_high[part], self.y_low[part], self.y_high[part],
            self.speed_low[part], self.speed_high[part], exempt, self.cut_in, self.rear,
        )

    def braked_by(self, deceleration: npt.ArrayLike, bounds: TrafficBounds) -> ReachableSets:
        """These sets with the exemption lifted at every instant at which the ego
        decelerates (m/s², one per instant) harder than the traffic's own braking
        bound: a follower answers for its distance only behind a front vehicle that
        brakes within the bound (RSS)."""
        if self.exempt is None:
            return self
        within = np.asarray(deceleration, dtype=float).reshape(-1, 1) <= bounds.max_braking
        return dataclasses.replace(self, exempt=self.exempt & within)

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
    period: float = math.inf,
    exempt: npt.ArrayLike | None = None,
) -> ReachableSets:
    """Reachable sets of `others` at each of `times` (s from now, ≥ 0), shape (K, M).

    Speeds below 0 are taken as 0 (vehicles do not reverse); `speed_limit`
    (m/s) is the road's, which bounds IDM's target speed. With `bounds.bounded_periods`
    the bounds hold for that many decision periods of `period` s; later each set
    moves at the vehicle's observed speed. `exempt` marks the followers the ego is
    not responsible for (`ReachableSets.exempt`).
    """
    b = bounds or TrafficBounds()
    tau = np.asarray(times, dtype=float).reshape(-1, 1)
    held = b.bounded_time(period)
    bounded = np.minimum(tau, held)
    beyond = tau - bounded
    x = np.asarray(others.x, dtype=float)[None, :]
    y = np.asarray(others.y, dtype=float)[None, :]
    vx = np.maximum(np.asarray(others.vx, dtype=float), 0.0)[None, :]
    v = np.maximum(np.asarray(others.speed, dtype=float), 0.0)[None, :]
    cap = np.maximum(v, speed_limit)
    course = progress_share(v, bounded, b)
    if b.lateral_control_speed == 0:  # lane keeping: progress at the observed course
        course = np.where(v > 0, np.minimum(vx / np.where(v > 0, v, 1.0), 1.0), 1.0)
    reach = b.lateral_reach(bounded)
    mask = None if exempt is None else np.asarray(exempt, dtype=bool).reshape(1, -1)
    return ReachableSets(
        x_low=x + course * _braking_distance(v, bounded, b.max_braking) + vx * beyond,
        x_high=x + _accelerating_distance(v, cap, bounded, b.max_acceleration) + vx * beyond,
        y_low=y - reach,
        y_high=y + reach,
        speed_low=course * np.maximum(v - b.max_braking * bounded, 0.0),
        speed_high=np.minimum(v + b.max_acceleration * bounded, cap),
        exempt=mask,
    )


def progress_share(speed: npt.ArrayLike, until: npt.ArrayLike, bounds: TrafficBounds) -> Array:
    """c: the least share of its speed a vehicle moving at `speed` (m/s, ≥ 0) puts into
    x-progress until `until` s (broadcast), while it may change lanes:
    √(1 − (s / v_end)²)⁺ with v_end its lowest speed by then; 1 when lane changes are
    not bounded (s = 0). c only falls with `until`, so c(τ)·(distance by τ) bounds the
    progress by τ from below."""
    s = bounds.lateral_control_speed
    v_end = np.maximum(
        np.asarray(speed, dtype=float) - bounds.max_braking * np.asarray(until, dtype=float), 0.0
    )
    if s == 0:
        return np.ones_like(v_end)  # the nominal model: no lane change
    with np.errstate(divide="ignore"):
        ratio = np.where(v_end > s, s / np.where(v_end > 0, v_end, 1.0), 1.0)
    return np.sqrt(1.0 - ratio**2)


def predicted_sets(
    others: OtherVehicles, ego_y: float, times: npt.ArrayLike, road: Any, bounds: TrafficBounds,
    period: float, *, ego_x: float, ego_speed: float, length: float, frame_dt: float,
) -> ReachableSets:
    """The traffic model's sets of `others` at `times` (s after the decision): bounded
    for the decision periods of `period` s it commits to, with the followers in the
    lane of the ego (at lateral position `ego_y`) exempt when it exempts them.

    With `follower_distance` a follower is exempt only while it has its RSS distance
    behind the ego (at `ego_x`, `ego_speed`; vehicles `length` long; the traffic responds
    within a frame of `frame_dt` s), and the vehicles of the other lanes are marked
    `ReachableSets.cut_in`.

    `road` is read by attribute (`speed_limit`, `lane_width`, `lanes`: a
    `rtaa.spec.mission.Road`), since the model's room does not import the spec.
    """
    exempt = cut_in = None
    rear = bounds.rear_response(frame_dt)
    own = lane_index(ego_y, road.lane_width, road.lanes)
    lanes = lane_index(np.asarray(others.y, dtype=float), road.lane_width, road.lanes)
    if bounds.responsible_only:
        exempt = lanes == own
        if rear is not None:
            speed = np.maximum(np.asarray(others.speed, dtype=float), 0.0)
            distance = ego_x - np.asarray(others.x, dtype=float) - length
            needed = safe_longitudinal_distance(speed, max(ego_speed, 0.0), rear)
            exempt = exempt & (distance >= needed)
    if rear is not None:
        cut_in = (lanes != own).reshape(1, -1)
    sets = reachable_sets(others, times, road.speed_limit, bounds, period, exempt)
    return dataclasses.replace(sets, cut_in=cut_in, rear=rear)


def ttc_sets(
    others: OtherVehicles, times: npt.ArrayLike, speed_limit: float, bounds: TrafficBounds,
    period: float,
) -> ReachableSets:
    """The sets TTC is judged against: the bounds' own, or the observed motion
    (`NOMINAL`) when the model judges TTC there (`TrafficBounds.observed_ttc`)."""
    chosen = NOMINAL if bounds.observed_ttc else bounds
    return reachable_sets(others, times, speed_limit, chosen, period)
