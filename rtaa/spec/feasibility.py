"""Static mission feasibility: a physical lower bound on what the rest of a mission needs.

S_m holds at a state when no obligation is already violated and a lower bound
on the time and fuel needed to visit the remaining checkpoints (in order, with
the lane changes they need) and reach the goal fits in the deadlines and the
budget. This module computes that bound for a mission and a `Progress`: once,
from the start state, for `rtaa check` (`analyse`), and at run time on every
predicted successor (`FeasibilityBound`, precomputed once per mission; the
successor-safe monitor evaluates a compiled twin of it with the same
floating-point operations, `rtaa.monitor.mission_kernel`).

The bound is sound for every vehicle that obeys two physical limits, and never
over-estimates for one (docs/physics.md gives the argument term by term):

- its speed never exceeds v_max = max(speed limit, current speed), so it
  covers a longitudinal distance d in no less than d / v_max;
- its lateral speed never exceeds lane_width / lane_change_time (a lane change,
  centre to centre, takes at least `VehicleParams.lane_change_time`).

Its lane index is the lane whose centre is closest (as in highway-env), so the
index changes halfway between two centres; the bound tracks the interval of
lateral positions the vehicle can have reached instead of counting lane changes.
"""

from __future__ import annotations

import math

from rtaa.spec.geometry import lateral_findings
from rtaa.spec.lint import Finding, lint
from rtaa.spec.mission import Mission
from rtaa.spec.obligations import Obligation, Progress, impossible, span
from rtaa.spec.runnable import runnable
from rtaa.spec.visits import MAX_ENUMERATED, MAX_ORDERS, Plan, Stop, VisitPlans, lane_band

__all__ = [
    "MAX_ENUMERATED",
    "MAX_ORDERS",
    "FeasibilityBound",
    "Finding",
    "Obligation",
    "Plan",
    "Progress",
    "Stop",
    "analyse",
    "is_feasible",
    "lower_bound",
]

_INF = math.inf


def _gap(low: float, high: float, band_low: float, band_high: float) -> float:
    """Lateral distance from [low, high] to [band_low, band_high], m."""
    if high < band_low:
        return band_low - high
    if low > band_high:
        return low - band_high
    return 0.0


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class FeasibilityBound:
    """The lower bound of one mission, precomputed so that one evaluation is a
    few dozen float operations per visiting order; build it with `from_mission`."""

    __slots__ = (
        "_budget_fuel",
        "_budget_time",
        "_fuel",
        "_goal",
        "_goal_band",
        "_lane_bands",
        "_lateral",
        "_limit",
        "_visits",
        "mission",
    )

    def __init__(self, mission: Mission, max_enumerated: int = MAX_ENUMERATED) -> None:
        road, goal, vehicle = mission.road, mission.goal, mission.vehicle
        self.mission = mission
        self._limit = road.speed_limit
        # Seconds per metre of lateral travel: a lane width takes ≥ lane_change_time.
        self._lateral = max(vehicle.lane_change_time, 0.0) / road.lane_width
        self._lane_bands = road  # one lane's band is computed when asked: no per-lane table
        self._goal = goal
        self._goal_band = lane_band(road, *goal.lanes) if goal.lanes else (-_INF, _INF)
        self._visits = VisitPlans(mission, max_enumerated)
        self._budget_time = _INF if mission.budget.time is None else mission.budget.time
        self._budget_fuel = _INF if mission.budget.fuel is None else mission.budget.fuel
        self._fuel = (vehicle.fuel_idle, vehicle.fuel_per_metre, vehicle.fuel_drag)
    @classmethod
    def from_mission(
        cls, mission: Mission, max_enumerated: int = MAX_ENUMERATED
    ) -> FeasibilityBound:
        """The bound of `mission`, ready to evaluate on many `Progress` values; with
        more than `max_enumerated` checkpoints left, unordered ones are bounded one
        by one instead of trying every visiting order."""
        return cls(mission, max_enumerated)

    # --- what an evaluation reads; public for compiled twins of the bound -----

    @property
    def speed_limit(self) -> float:
        """The road's speed limit, m/s (v_max is the larger of it and the current speed)."""
        return self._limit

    @property
    def lateral(self) -> float:
        """Seconds per metre of lateral travel, at least (lane_change_time / lane_width)."""
        return self._lateral

    @property
    def goal_band(self) -> tuple[float, float]:
        """Lateral positions counted as the goal's lanes, m."""
        return self._goal_band

    @property
    def budget(self) -> tuple[float, float]:
        """(time budget s, fuel budget L); inf when not set."""
        return self._budget_time, self._budget_fuel

    @property
    def fuel_constants(self) -> tuple[float, float, float]:
        """(idle L/s, per metre L/m, drag L·s²/m³) of the fuel lower bound."""
        return self._fuel

    def plan(self, remaining: tuple[str, ...]) -> Plan:
        """The visiting orders tried when `remaining` checkpoints are left (cached;
        `rtaa.spec.visits`). Raises `ConfigError` for a checkpoint the mission lacks."""
        return self._visits.plan(remaining)

    # --- the bound ------------------------------------------------------------

    def _earliest(self, p: Progress) -> tuple[list[float], float, float] | Obligation:
        """Per checkpoint index the earliest visit time, the earliest goal time and
        the least distance still to drive; or the obligation that can no longer be met.

        For each visiting order, visit k happens no earlier than
          - t0 + (p_k − x) / v_max, with p_k = max(x, start_1..start_k) (the vehicle
            must have reached p_k and position never decreases), and
          - visit k−1 plus the time to move laterally from where the vehicle can be
            then into checkpoint k's lane at lateral speed ≤ lane_width / lane_change_time.
        The earliest over all orders the positions allow bounds every real drive.
        """
        plan = self.plan(p.remaining)
        if plan.failure is not None:
            return plan.failure
        x, t0 = p.position, p.time
        # Fail safe: a state that is not a number is never judged feasible.
        if not _finite(x, t0, p.speed, p.fuel, 0.0 if p.y is None else p.y):
            return impossible("state", f"the state is not finite: {p}")
        v_max = max(self._limit, p.speed)
        k = self._lateral
        road = self._lane_bands
        on_road = isinstance(p.lane, int) and 0 <= p.lane < road.lanes
        band = lane_band(road, p.lane, p.lane) if on_road else (-_INF, _INF)
        low0, high0 = band if p.y is None else (p.y, p.y)
        goal = self._goal
        far = max(x, goal.start)
        for stop in plan.stops:
            if x > stop.reach:
                return self._passed(stop, x)
            far = max(far, stop.start)
        if far > goal.end:
            return impossible("goal", f"goal ({span(goal.start, goal.end)}) is already "
                               f"passed at {x:.1f} m")
        earliest = [_INF] * len(self._visits.stops)
        best_goal = _INF
        g_low, g_high = self._goal_band
        for seq in plan.sequences:
            pos, now, low, high = x, t0, low0, high0
            times = []
            for stop in seq:
                if stop.start > pos:
                    pos = stop.start
                if pos > stop.reach:
                    break
                gap = _gap(low, high, stop.band_low, stop.band_high)
                t = max(t0 + (pos - x) / v_max, now + gap * k)
                # Where the vehicle can be at t, inside the checkpoint's lane.
                if k == 0.0:
                    low, high = stop.band_low, stop.band_high
                else:
                    r = max((t - now) / k, gap)
                    edge = stop.band_low if high < stop.band_low else stop.band_high
                    low, high = max(low - r, stop.band_low), min(high + r, stop.band_high)
                    if low > high:  # binary rounding at a band edge
                        low = high = edge
                now = t
                times.append(t)
            else:
                t_goal = max(t0 + (far - x) / v_max, now + _gap(low, high, g_low, g_high) * k)
                best_goal = min(best_goal, t_goal)
                for stop, t in zip(seq, times, strict=True):
                    if t < earliest[stop.index]:
                        earliest[stop.index] = t
        for stop in plan.loose:
            gap = _gap(low0, high0, stop.band_low, stop.band_high)
            t = max(t0 + (max(x, stop.start) - x) / v_max, t0 + gap * k)
            earliest[stop.index] = t
            best_goal = max(best_goal, t)
        if best_goal == _INF:
            names = ", ".join(s.name for s in plan.stops)
            return impossible("order", f"no order of visiting checkpoints {names} fits "
                               f"their ranges from {x:.1f} m")
        return earliest, best_goal, far - x

    def _passed(self, stop: Stop, x: float) -> Obligation:
        if x > stop.end:
            why = f"is already passed at {x:.1f} m without a visit"
        else:
            why = f"can no longer be visited before the goal: the vehicle is at {x:.1f} m"
        return impossible(f"checkpoint {stop.name}",
                           f"checkpoint {stop.name} ({span(stop.start, stop.end)}) {why}")

    def _least_fuel(self, distance: float, least_time: float, time_left: float) -> float:
        """Least fuel, L, to drive `distance` m in a time T ∈ [least_time, time_left].

        Fuel ≥ ∫ idle + per_metre·v + drag·v³ dt (the acceleration term is ≥ 0);
        with S ≥ distance the path length, Jensen gives ∫ v³ dt ≥ S³/T², so fuel
        ≥ idle·T + per_metre·D + drag·D³/T², a convex function of T minimised here.
        """
        idle, per_metre, drag = self._fuel
        low = max(least_time, 0.0)
        if distance <= 0.0:
            return idle * low
        # 0 = d/dT (idle·T + drag·D³/T²) at T* = D·(2·drag/idle)^(1/3).
        best = distance * (2.0 * drag / idle) ** (1.0 / 3.0) if idle > 0 else _INF
        duration = min(max(best, low), max(time_left, low))
        if duration == _INF:
            return per_metre * distance
        # Products, not powers: the compiled twin evaluates exactly these operations.
        cube, square = distance * distance * distance, duration * duration
        # x/0 as IEEE (and the compiled twin) has it: inf, or nan for 0/0; a
        # budget of no time left is a bound, not a ZeroDivisionError. A drag
        # constant of 0 drops the term, as CasADi folds 0·x/y to 0.
        pull = drag * cube
        if drag == 0.0:
            drag_term = 0.0
        else:
            drag_term = pull / square if square else (math.inf if pull > 0 else math.nan)
        return idle * duration + per_metre * distance + drag_term

    def _needs(self, p: Progress) -> tuple[list[float], float, float] | Obligation:
        """The earliest times per checkpoint index, the earliest goal time and the
        least total fuel; or the obligation that can no longer be met."""
        found = self._earliest(p)
        if isinstance(found, Obligation):
            return found
        earliest, goal_time, distance = found
        fuel = 0.0
        if self._budget_fuel < _INF:
            time_left = self._budget_time - p.time
            fuel = p.fuel + self._least_fuel(distance, goal_time - p.time, time_left)
        return earliest, goal_time, fuel

    def obligations(self, p: Progress) -> tuple[Obligation, ...]:
        """The obligations of the rest of the mission from `p`: the deadline of each
        remaining checkpoint that has one, the time budget and the fuel budget
        (those that are set); or the one obligation that can no longer be met."""
        found = self._needs(p)
        if isinstance(found, Obligation):
            return (found,)
        earliest, goal_time, fuel = found
        out = [
            Obligation(f"checkpoint {s.name}", earliest[s.index], s.deadline, "s")
            for s in self.plan(p.remaining).stops
            if s.deadline < _INF
        ]
        if self._budget_time < _INF:
            out.append(Obligation("budget.time", goal_time, self._budget_time, "s"))
        if self._budget_fuel < _INF:
            out.append(Obligation("budget.fuel", fuel, self._budget_fuel, "L"))
        return tuple(out)

    def is_feasible(self, p: Progress) -> bool:
        """True when every obligation from `p` has a margin ≥ 0 (as `obligations`,
        without building them: the check of S_m at a state)."""
        found = self._needs(p)
        if isinstance(found, Obligation):
            return False
        earliest, goal_time, fuel = found
        for s in self.plan(p.remaining).stops:
            if not earliest[s.index] <= s.deadline:
                return False
        return goal_time <= self._budget_time and fuel <= self._budget_fuel


# --- module-level API ----------------------------------------------------------

_last: tuple[Mission, FeasibilityBound] | None = None


def _bound(mission: Mission) -> FeasibilityBound:
    # One-entry cache by identity: hashing a Mission walks all of it, and a
    # caller evaluating successors passes the same Mission object every time.
    global _last
    last = _last
    if last is not None and last[0] is mission:
        return last[1]
    bound = FeasibilityBound.from_mission(mission)
    _last = (mission, bound)
    return bound


def lower_bound(mission: Mission, progress: Progress) -> tuple[Obligation, ...]:
    """The obligations of the rest of `mission` from `progress` (see
    `FeasibilityBound.obligations`); `needed` never over-estimates."""
    return _bound(mission).obligations(progress)


def is_feasible(mission: Mission, progress: Progress) -> bool:
    """True when nothing is already impossible and every margin is ≥ 0."""
    return _bound(mission).is_feasible(progress)


def analyse(mission: Mission) -> tuple[Finding, ...]:
    """Everything `rtaa check` reports about a compiled mission: the E-INFEASIBLE
    obligations from the start state (time and fuel, then the lateral geometry of
    `rtaa.spec.geometry`), then the warnings of `rtaa.spec.lint.lint`,
    then what `rtaa.spec.runnable` finds (a spec check accepts must run)."""
    found = []
    for o in lower_bound(mission, Progress.at_start(mission)):
        if not o.margin >= 0:
            found.append(Finding("E-INFEASIBLE", o.subject, o.message, _hint(mission, o)))
    if not found:  # one verdict per mission: the geometry only when time fits
        found.extend(lateral_findings(mission))
    return (*found, *lint(mission), *runnable(mission))


def _hint(mission: Mission, o: Obligation) -> str | None:
    if o.reason:
        return None
    v = max(mission.road.speed_limit, mission.start.speed)
    if o.unit == "L":
        return (f"even the most economical drive at ≤ {v:g} m/s needs that much; "
                "raise the fuel budget or shorten the mission")
    fix = ("move the deadline later or the checkpoint closer" if o.subject.startswith("checkpoint")
           else "raise the time budget or shorten the mission")
    return (f"that is the earliest arrival at ≤ {v:g} m/s with lane changes of "
            f"≥ {mission.vehicle.lane_change_time:g} s; {fix}")
