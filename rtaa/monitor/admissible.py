"""The admissible region A = S_p ∩ S_m, checked one state at a time.

These are the definitions every monitor, fallback and the ground-truth oracle
share, written plainly in numpy and Python. The successor-safe monitor's hot
path (`rtaa.monitor.kernel`) computes the same quantities in compiled CasADi,
and the tests hold the two to each other.

**S_p** (`platform_violation`): gap ≥ d, TTC ≥ τ, road margin ≥ m, as
docs/language.md defines them, and never a gap of 0 (a collision: `gap_limit`).
The other vehicles are given either exactly
(`OtherVehicles`: a real state) or as reachable sets (`ReachableSets`: a
predicted one). For sets, each quantity is its worst case over every position
the others could occupy:

- gap: the distance from the ego's footprint to the nearest point of each
  vehicle's box, grown by the footprint — exactly the gap of the definition
  when the boxes are points;
- TTC: the definition takes the *nearest* vehicle ahead in the ego's lane band
  (and the target lane's during a lane change). Vehicle j can be that one when
  it can count (its box meets a band), can be ahead, and can be nearer than
  every vehicle that surely counts and is surely ahead; its worst TTC is then
  (max(x_low, x_ego) − x_ego − length) / (v_ego − v_low) when closing. The worst
  over all such j is the worst TTC; with point boxes it is the definition's TTC
  (on an exact tie between two nearest vehicles it takes the smaller of theirs);
- road margin depends on the ego alone;
- safe distance (responsibility-aware traffic, `TrafficBounds.safe_distance`):
  the least headway − d_min over every vehicle that can be ahead in the ego's
  lane band or target band, d_min RSS's safe longitudinal distance
  (`rtaa.model.rss`) between the ego's speed and the vehicle's lowest speed; a
  predicate of the traffic model, not of the spec (its limit is 0).

Followers the traffic model exempts (`ReachableSets.exempt`: behind the ego in
its own lane, responsible for their own distance) are left out of the gap where
their set lies surely behind the ego.

**S_m** (`mission_violation`): no component of the mission automaton is in a
rejecting location at z, and the feasibility lower bound
(`rtaa.spec.feasibility`) from (x, z) fits the budget and the deadlines, with
the remaining checkpoints those the automaton has not visited.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rtaa.model.platform import lane_index, road_margin
from rtaa.model.reachable import ReachableSets, TrafficBounds
from rtaa.model.reachable import predicted_sets as reachable_predicted_sets
from rtaa.model.rss import RssParams, safe_longitudinal_distance
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import Violation
from rtaa.spec.automaton import MissionAutomaton, MissionState
from rtaa.spec.feasibility import FeasibilityBound, Progress
from rtaa.spec.formula import AtRegion, Cmp, Conj, Disj, Neg, Overlaps, Sample, StateFormula
from rtaa.spec.mission import Mission
from rtaa.spec.predicates import GOAL_REACHED, VISITED, at_checkpoint, at_goal, in_restricted

__all__ = [
    "APART",
    "CHECKED_PREDICATES",
    "PLATFORM_PREDICATES",
    "SAFE_DISTANCE",
    "MissionAdmissibility",
    "PlatformValues",
    "current_sample",
    "gap_limit",
    "mission_violation",
    "platform_limits",
    "platform_values",
    "platform_violation",
    "predicted_sets",
    "reads_traffic",
    "region_atoms",
]

Array = npt.NDArray[np.float64]

PLATFORM_PREDICATES = ("gap", "ttc", "road_margin")
"""The S_p predicates of the spec, in the order a violation at one instant is reported."""

APART = math.ulp(0.0)
"""The least gap S_p accepts whatever the spec's limit, m: a gap of 0 is a touch or an
overlap, a collision even under ``gap >= 0 m``."""


def gap_limit(mission: Mission) -> float:
    """The gap S_p requires, m: the spec's, but never below `APART`."""
    return max(mission.platform.gap, APART)


SAFE_DISTANCE = "safe_distance"
"""The traffic model's own predicate (RSS's safe distance to a leader), checked last."""

CHECKED_PREDICATES = (*PLATFORM_PREDICATES, SAFE_DISTANCE)
"""Every S_p predicate a monitor checks, in report order (the kernel's codes 1..4)."""


def platform_limits(mission: Mission) -> dict[str, float]:
    """The limit of each of `CHECKED_PREDICATES`: value − limit < 0 is a violation."""
    limits = mission.platform
    return {"gap": gap_limit(mission), "ttc": limits.ttc, "road_margin": limits.road_margin,
            SAFE_DISTANCE: 0.0}


# --- S_p ------------------------------------------------------------------------


@dataclass(frozen=True)
class PlatformValues:
    """Worst-case S_p quantities of the ego at K instants, each of shape (K,)."""

    gap: Array
    """m."""
    ttc: Array
    """s; inf when no vehicle ahead can be closed on."""
    road_margin: Array
    """m; negative when off road."""
    safe_distance: Array | None = None
    """headway − RSS d_min to the worst leader, m (inf: none); None when not checked."""

    def margins(self, mission: Mission) -> Array:
        """value − limit per predicate (rows in `PLATFORM_PREDICATES` order, then the
        safe distance when checked), shape (3, K) or (4, K)."""
        limits = platform_limits(mission)
        rows = [self.gap - limits["gap"], self.ttc - limits["ttc"],
                self.road_margin - limits["road_margin"]]
        if self.safe_distance is not None:
            rows.append(self.safe_distance - limits[SAFE_DISTANCE])
        return np.stack(rows)

    @staticmethod
    def predicates(rows: int) -> tuple[str, ...]:
        """The names of the first `rows` rows of `margins`."""
        return CHECKED_PREDICATES[:rows]


def _interval_distance(point: Array, low: Array, high: Array) -> Array:
    """Distance from `point` to the interval [low, high] (0 inside)."""
    return np.maximum(np.maximum(low - point, point - high), 0.0)


def _band_membership(
    lane: Array, target: Array, sets: ReachableSets, mission: Mission
) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """(can count, surely counts): whether each box can meet / lies inside the band
    of the ego's lane or of its target lane."""
    car, w = mission.vehicle, mission.road.lane_width
    reach = w / 2 + car.width / 2
    counts = np.zeros(sets.y_low.shape, dtype=bool)
    inside = np.zeros(sets.y_low.shape, dtype=bool)
    for centre in (lane * w, target * w):
        counts |= _interval_distance(centre, sets.y_low, sets.y_high) < reach
        inside |= (sets.y_low > centre - reach) & (sets.y_high < centre + reach)
    return counts, inside


def _worst_safe_distance(
    ex: Array, ev: Array, counts: npt.NDArray[np.bool_], sets: ReachableSets, mission: Mission,
    rss: RssParams,
) -> Array:
    """min over the vehicles that can be ahead in a band of headway − d_min (inf: none)."""
    headway = sets.x_low - ex - mission.vehicle.length
    d_min = safe_longitudinal_distance(ev, sets.speed_low, rss)
    values = np.where(counts & (sets.x_high > ex), headway - d_min, np.inf)
    if sets.cut_in is not None and sets.rear is not None:
        # A cut-in leaves every vehicle surely behind it in a band it drives into its
        # RSS distance (the vehicle as the rear, at its highest speed).
        behind = ex - sets.x_high
        rear = safe_longitudinal_distance(sets.speed_high, np.maximum(ev, 0.0), sets.rear)
        owed = sets.cut_in & counts & (behind >= 0)
        values = np.minimum(values, np.where(owed, behind - mission.vehicle.length - rear,
                                             np.inf))
    return np.min(values, axis=-1, initial=np.inf)


def _worst_ttc(
    ex: Array, ev: Array, counts: npt.NDArray[np.bool_], inside: npt.NDArray[np.bool_],
    sets: ReachableSets, mission: Mission,
) -> Array:
    car = mission.vehicle
    # Vehicles that count and are ahead whatever they do bound how near the others can be.
    sure = inside & (sets.x_low > ex)
    sure_x = np.where(sure, sets.x_high, np.inf)
    if sure_x.shape[-1] >= 2:
        two = np.partition(sure_x, 1, axis=-1)
        first, second = two[..., :1], two[..., 1:2]
    else:
        first, second = sure_x, np.full(sure_x.shape, np.inf)
    nearest_other = np.where(sure_x == first, second, first)
    x_near = np.maximum(sets.x_low, ex)
    can = counts & (sets.x_high > ex) & (x_near <= nearest_other)
    closing = ev - sets.speed_low
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        times = np.maximum(x_near - ex - car.length, 0.0) / closing
    times = np.where(can & (closing > 0), times, np.inf)
    return np.min(times, axis=-1, initial=np.inf)


def platform_values(
    mission: Mission,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    speed: npt.ArrayLike,
    target_lane: npt.ArrayLike,
    sets: ReachableSets,
    rss: RssParams | None = None,
    ttc_sets: ReachableSets | None = None,
) -> PlatformValues:
    """Worst-case S_p quantities of the ego at (x, y, speed)[k] against `sets` at instant k.

    `target_lane` is the lane of the command held (a scalar or one per instant);
    the ego's lane is the one whose centre is nearest to y. With `rss` (the ego's
    response, `rtaa.model.rss.ego_response`) the safe distance is computed too; TTC is
    judged against `ttc_sets` when given (`rtaa.model.reachable.ttc_sets`), else `sets`.
    """
    road, car = mission.road, mission.vehicle
    ey = np.atleast_1d(np.asarray(y, dtype=float))
    ex = np.atleast_1d(np.asarray(x, dtype=float))[:, None]
    ev = np.atleast_1d(np.asarray(speed, dtype=float))[:, None]
    with np.errstate(invalid="ignore"):  # a NaN y has no lane; its margins are NaN anyway
        lane = lane_index(ey, road.lane_width, road.lanes).astype(float)[:, None]
    target = np.broadcast_to(np.asarray(target_lane, dtype=float), ey.shape)[:, None]
    dx = np.maximum(_interval_distance(ex, sets.x_low, sets.x_high) - car.length, 0.0)
    if sets.exempt is not None:
        dx = np.where(sets.exempt & (sets.x_high <= ex), np.inf, dx)
    dy = np.maximum(_interval_distance(ey[:, None], sets.y_low, sets.y_high) - car.width, 0.0)
    gap = np.min(np.hypot(dx, dy), axis=-1, initial=np.inf)
    counts, inside = _band_membership(lane, target, sets, mission)
    if ttc_sets is None:
        ttc = _worst_ttc(ex, ev, counts, inside, sets, mission)
    else:
        ttc = _worst_ttc(ex, ev, *_band_membership(lane, target, ttc_sets, mission), ttc_sets,
                         mission)
    margin = road_margin(ey, car.width, road.lane_width, road.lanes)
    safe = None if rss is None else _worst_safe_distance(ex, ev, counts, sets, mission, rss)
    return PlatformValues(gap, ttc, margin, safe)


def predicted_sets(
    mission: Mission, inp: MonitorInput, times: npt.ArrayLike, bounds: TrafficBounds,
    period: float, others: OtherVehicles | None = None,
) -> ReachableSets:
    """`rtaa.model.reachable.predicted_sets` of the other vehicles (`inp`'s, or
    `others`) around the ego of `inp` on `mission`'s road."""
    vehicles = inp.others if others is None else others
    return reachable_predicted_sets(
        vehicles, inp.y, times, mission.road, bounds, period, ego_x=inp.x, ego_speed=inp.speed,
        length=mission.vehicle.length, frame_dt=1 / mission.simulation.frequency,
    )


def platform_violation(
    mission: Mission,
    x: float,
    y: float,
    speed: float,
    target_lane: int,
    others: OtherVehicles | ReachableSets,
    step: int = 0,
) -> Violation | None:
    """The first S_p predicate the ego at (x, y, speed) violates, or None when in S_p.

    `others` are the other vehicles exactly (a real state) or their reachable
    sets at this instant (K = 1); `step` is the k recorded in the violation.
    A NaN anywhere counts as a violation (its margin is NaN).
    """
    sets = others if isinstance(others, ReachableSets) else ReachableSets.exact(others)
    margins = platform_values(mission, x, y, speed, target_lane, sets).margins(mission)[:, 0]
    for name, margin in zip(PLATFORM_PREDICATES, margins.tolist(), strict=True):
        if not margin >= 0:
            return Violation(name, "S_p", step, margin)
    return None


# --- S_m ------------------------------------------------------------------------


def region_atoms(mission: Mission) -> tuple[AtRegion | Overlaps, ...]:
    """The region atoms of the mission: ``at`` every checkpoint and the goal, ``in``
    every restricted region — every place whose entry changes the automaton."""
    atoms: list[AtRegion | Overlaps] = [at_checkpoint(c) for c in mission.checkpoints]
    atoms.append(at_goal(mission.goal, mission.road))
    atoms += [in_restricted(r, mission.road, mission.vehicle) for r in mission.restricted]
    return tuple(atoms)


def _compares(formula: StateFormula, variables: frozenset[str]) -> bool:
    """Whether `formula` compares one of `variables`."""
    if isinstance(formula, Cmp):
        return formula.var in variables
    if isinstance(formula, Neg):
        return _compares(formula.operand, variables)
    if isinstance(formula, Conj | Disj):
        return any(_compares(f, variables) for f in formula.operands)
    return False


def reads_traffic(automaton: MissionAutomaton) -> bool:
    """Whether the automaton reads a Sample's gap or TTC (a rule on them): otherwise
    S_m is the same whatever values they hold."""
    traffic = frozenset({"gap", "ttc"})
    return any(_compares(e.guard, traffic) for a in automaton.components for e in a.edges)


def _predicate_of(component: str) -> str:
    # Violation names: a rejected checkpoint component means the checkpoint is missed.
    return f"{component} missed" if component.startswith("checkpoint ") else component


class MissionAdmissibility:
    """S_m of one mission: its automaton's rejecting locations and the feasibility bound.

    Built once per mission; `violation` is the check the monitor makes at every
    predicted successor and the oracle at every real state.
    """

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.automaton = MissionAutomaton.from_mission(mission)
        """The mission automaton ẑ is a state of."""
        self.bound = FeasibilityBound.from_mission(mission)
        """The feasibility lower bound, precomputed."""
        self._names = tuple(c.name for c in mission.checkpoints)
        self._last: tuple[MissionState, tuple[str, ...], bool] | None = None
        self._valid: MissionState | None = None

    def remaining(self, state: MissionState) -> tuple[str, ...]:
        """Checkpoints not yet visited at `state`, in declaration order."""
        return self._facts(state)[1]

    def _facts(self, state: MissionState) -> tuple[MissionState, tuple[str, ...], bool]:
        # automaton.step returns the very same object when nothing moves, so along a
        # prediction this cache almost always hits by identity.
        last = self._last
        if last is not None and last[0] is state:
            return last
        visited = self.automaton.visited(state)
        remaining = tuple(n for n in self._names if n not in visited)
        self._last = last = (state, remaining, self.automaton.is_rejecting(state))
        return last

    def progress(self, state: MissionState, sample: Sample) -> Progress:
        """The feasibility bound's view of (x, z): where the vehicle is and what is left."""
        return Progress(
            sample.position, sample.lane, sample.speed, sample.time, sample.fuel,
            self.remaining(state), sample.y,
        )

    def succeeded(self, state: MissionState) -> bool:
        """The mission succeeded at z: the goal reached and every component accepting.
        The episode ends there, so a predicted successor after it is not judged."""
        automaton = self.automaton
        return automaton.goal_reached(state) and automaton.is_accepting(state)

    def violation(self, state: MissionState, sample: Sample, step: int = 0) -> Violation | None:
        """Why (x, z) ∉ S_m — a rejecting component, else the tightest broken
        obligation of the feasibility bound — or None when (x, z) ∈ S_m.

        `sample` is x as the mission sees it (position, lane, y, speed, time, fuel).
        """
        _, remaining, rejecting = self._facts(state)
        if rejecting:
            component = self.automaton.violations(state)[0]
            return Violation(_predicate_of(component), "S_m", step, -math.inf)
        progress = Progress(
            sample.position, sample.lane, sample.speed, sample.time, sample.fuel, remaining,
            sample.y,
        )
        if self.bound.is_feasible(progress):
            return None
        broken = [o for o in self.bound.obligations(progress) if not o.margin >= 0]
        if not broken:  # a NaN the bound refused without naming an obligation
            return Violation("feasibility", "S_m", step, math.nan)
        worst = min(broken, key=lambda o: o.margin if not math.isnan(o.margin) else -math.inf)
        return Violation(f"feasibility {worst.subject}", "S_m", step, worst.margin)

    def restored(self, visited: frozenset[str], goal_reached: bool) -> MissionState | None:
        """z rebuilt from what an observation keeps (visited checkpoints, goal reached),
        or None when the mission has rules, whose history cannot be rebuilt.

        Without rules this loses nothing S_m needs: a checkpoint already missed
        or a budget already exceeded is rejected again by the first sample read
        (position or time is still past it), an order already broken is found
        by the feasibility bound, and a restricted entry ends the episode.
        """
        locations = []
        for component in self.automaton.components:
            kind = component.kind
            if kind == "rule":
                return None
            if kind == "checkpoint":
                name = component.name.removeprefix("checkpoint ")
                locations.append(VISITED if name in visited else 0)
            elif kind == "order":
                done = 0
                while done < len(self.mission.order) and self.mission.order[done] in visited:
                    done += 1
                locations.append(done)
            elif kind == "goal":
                locations.append(GOAL_REACHED if goal_reached else 0)
            else:
                locations.append(0)
        return MissionState(tuple(locations), (0.0,) * len(locations))

    def state_of(self, inp: MonitorInput) -> MissionState | None:
        """z_t of `inp`: its automaton state, or one restored from `visited` (None
        when neither is possible: a foreign or malformed state — a location that is
        not its component's, a register that is not finite — or rules with no
        state given)."""
        state = inp.mission_state
        if state is None:
            return self.restored(inp.visited, inp.goal_reached)
        if state is self._valid:  # frozen: checked once, by identity
            return state
        if not isinstance(state, MissionState):
            return None
        components = self.automaton.components
        if not (len(state.locations) == len(state.registers) == len(components)):
            return None
        # Every location one of its component's, every register a finite time.
        for location, register, component in zip(
            state.locations, state.registers, components, strict=True
        ):
            # type() rather than isinstance: a bool is not a location.
            if not (type(location) is int and 0 <= location < len(component.locations)):
                return None
            if not math.isfinite(register):
                return None
        self._valid = state
        return state


def current_sample(mission: Mission, inp: MonitorInput) -> Sample:
    """The mission's view of the current state of `inp` (gap and TTC exact)."""
    road = mission.road
    lane = int(lane_index(inp.y, road.lane_width, road.lanes))
    values = platform_values(
        mission, inp.x, inp.y, inp.speed, inp.target_lane, ReachableSets.exact(inp.others)
    )
    return Sample(
        time=inp.time, position=inp.x, lane=lane, y=inp.y, speed=inp.speed,
        gap=float(values.gap[0]), ttc=float(values.ttc[0]), fuel=inp.fuel,
    )


_checks: tuple[Mission, MissionAdmissibility] | None = None


def mission_violation(
    mission: Mission, state: MissionState, sample: Sample, step: int = 0
) -> Violation | None:
    """Why (x, z) ∉ S_m, or None (see `MissionAdmissibility.violation`); x is `sample`,
    z the automaton `state`. Keeps the last mission's automaton and bound."""
    global _checks
    if _checks is None or _checks[0] is not mission:
        _checks = (mission, MissionAdmissibility(mission))
    return _checks[1].violation(state, sample, step)
