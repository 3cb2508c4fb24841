"""The MPC fallback (``"mpc"``): restore mission feasibility with an optimal-control plan.

When the monitor rejects u_nom, this fallback plans the next N steps of δ
seconds (the spec's ``fallback mpc { horizon N; step δ }``) as a
`CommandPlan` — a (target lane, target speed) command per step — which the
world executes as planned (its tracking law turns each command into controls at
every frame, as it does for every command) and which the assurance loop checks
with the monitor's own S_p ∩ S_m before it runs.

How the non-convex parts are handled. Lanes are discrete and so are the two
ways around a restricted region or a slow leader; no smooth problem chooses
between them. So the fallback enumerates a few lane plans
(`rtaa.fallback.lane_plans`: toward the lane the mission wants now, toward it
one decision period later, stay; or stay and the two escapes) and, for each,
solves the speed problem of `rtaa.fallback.speed_ocp` — an OCP over the N target
speeds along that plan, a QP because along a fixed lane plan the tracking law's
longitudinal motion is linear. The mission enters three ways:

- constraints: S_p against the leaders and followers of the lanes the plan
  occupies, predicted with the monitor's traffic model (`Fallback.traffic`);
  the ego's centre kept short of a restricted region its footprint would
  overlap; short of a checkpoint window's end until the checkpoint's lane is
  reached; far enough along for the time budget and the checkpoint's deadline;
  the road's edges: every plan's lanes are on the road, and a plan whose
  footprint leaves the road (from a start on it) is not used;
- objective: progress toward the goal, then comfort (smooth target speeds);
- ranking: a plan's cost adds 10 per lane it ends from the lane the mission
  wants, so the checkpoint's lane (or the way out of a restricted lane) comes
  before progress.

Each plan's exact rollout (the shared model, `VehicleModel.frame_rollout`) is
checked row by row with numpy; plans whose rows hold are *admissible-looking*
and returned best first (`FallbackResult.alternatives`), the loop's own check
decides. When none holds, when the solver fails, or when the solve overruns its
deadline, the result is the emergency law with the cause.

Warm start: each plan starts from its previous solution shifted by the steps
executed since (one decision period), else from the current speed.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from rtaa.fallback.base import Fallback, FallbackResult, physical_state_is_finite, register_fallback
from rtaa.fallback.emergency import EmergencyLaw
from rtaa.fallback.lane_plans import LanePlan, MissionLanes
from rtaa.fallback.speed_ocp import SpeedProblem, SpeedSolution, rows_per_step
from rtaa.model.command import Command, CommandPlan
from rtaa.model.compiled import compiled, model_config, shared_model
from rtaa.model.platform import lane_index
from rtaa.model.predictor import bind_buffers
from rtaa.model.reachable import TrafficBounds, reachable_sets
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.model.vehicle import frames_per_period
from rtaa.spec.mission import Mission

__all__ = ["MPCFallback", "MPCSettings"]

SLOTS = 4
"""Vehicles the speed problem constrains: leader and follower in the plan's two lanes."""

_FAR = 1e6
"""Position bound of an empty vehicle slot, m (its rows are inactive anyway)."""


@dataclass(frozen=True)
class MPCSettings:
    """How the MPC fallback plans (the spec's fallback block gives horizon and step)."""

    horizon: int = 15
    """N: planned steps."""
    step: float = 0.2
    """δ: seconds per step (a whole number of simulation frames)."""
    deadline: float = 0.020
    """Wall-clock budget of one solve, s; overrunning it gives the emergency law."""
    solver: str = "daqp"
    """``"daqp"`` or ``"qpoases"`` (sqpmethod over that QP solver), or ``"ipopt"``."""
    max_iterations: int = 10
    """SQP iterations (ipopt: ten times this)."""
    lane_weight: float = 10.0
    """Ranking cost per lane a plan ends from the lane the mission wants."""
    margin: float = 0.5
    """Extra distance kept to gaps, regions and window ends, m."""
    plans: int = 2
    """Admissible-looking plans to find: the best and its alternatives. Lane plans are
    tried best first, so once this many are found the rest (ending further from the
    lane the mission wants, so ranked lower) are not solved."""
    max_acceleration: float = 6.0
    """Largest planned acceleration, m/s² (the physical limit highway-env gives its own
    traffic, `IDMVehicle.ACC_MAX`; the ego's tracking law itself has none)."""
    max_braking: float = 8.0
    """Largest planned braking, m/s² (the emergency law brakes harder)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise ValueError(f"MPC horizon must be an integer ≥ 1, found {self.horizon!r}")
        for name in ("step", "max_acceleration", "max_braking"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MPC {name} must be positive, found {getattr(self, name)}")
        if not self.deadline >= 0:
            raise ValueError(f"MPC deadline must be ≥ 0, found {self.deadline} s")
        if self.max_iterations < 0:
            raise ValueError(f"MPC max_iterations must be ≥ 0, found {self.max_iterations}")
        if self.plans < 1:
            raise ValueError(f"MPC plans must be ≥ 1, found {self.plans}")


@dataclass(frozen=True)
class _Candidate:
    plan: LanePlan
    solution: SpeedSolution
    states: np.ndarray
    violation: float
    cost: float

    @property
    def admissible(self) -> bool:
        """Solved, and every stated row holds on the exact rollout."""
        return self.solution.success and self.violation == 0.0


@register_fallback("mpc")
class MPCFallback(Fallback):
    """Optimal-control fallback: the best lane plan with its optimised speed profile.

    Options (keyword arguments of `make_fallback`): the fields of `MPCSettings`;
    horizon, step and deadline default to the mission's fallback block.
    """

    def __init__(
        self, mission: Mission, traffic: TrafficBounds | str | None = None, **options: object
    ) -> None:
        super().__init__(mission, traffic)
        block = mission.fallback
        defaults = {"horizon": block.horizon, "step": block.step,
                    "deadline": getattr(block, "deadline", MPCSettings.deadline)}
        self.settings = MPCSettings(**{**defaults, **options})  # type: ignore[arg-type]
        s = self.settings
        self.config = model_config(mission)
        self.frames_per_step = frames_per_period(mission.simulation.frequency, s.step)
        """m: frames per planned step."""
        self.steps_per_period = max(1, round(self.config.step_duration / s.step))
        """Planned steps executed before the next decision."""
        checked = mission.monitor.horizon * self.config.step_duration
        self.checked_steps = max(s.horizon, math.ceil(checked / s.step - 1e-9))
        """Steps over which a plan's rows must hold: N, or as many as the monitor checks
        (H decision periods; the plan's last command is held after its N steps)."""
        self.lanes = MissionLanes(mission, lookahead=self.checked_steps * s.step)
        self.emergency = EmergencyLaw(mission)
        frames = self.checked_steps * self.frames_per_step
        rollout = shared_model(self.config).frame_rollout(frames)
        self._rollout = compiled(("frame_rollout", self.config, frames), lambda: rollout, True)
        self._state = np.zeros(5)
        self._commands = np.zeros((frames, 2))
        self._frames = np.zeros((frames, 5))
        self._buffer, self._evaluate = bind_buffers(
            self._rollout, (self._state, self._commands), (self._frames,)
        )
        car = mission.vehicle
        self.problem = SpeedProblem(
            s.horizon, self.frames_per_step, SLOTS, self.config.frame_dt,
            self.config.gains.tau_acc, car.length, mission.platform.ttc, s.solver,
            s.max_iterations, hold=self.checked_steps - s.horizon,
        )  # fmt: skip
        self._warm: dict[tuple[int, bool], np.ndarray] = {}
        # One solve now, so that the first real one does not pay for the solver's
        # first-call set-up against its deadline.
        idle = np.ones(self.problem.parameter_size)  # any finite problem (scale 1)
        self.problem.solve(
            idle, np.full(self.problem.rows, -math.inf),
            np.full(self.problem.rows, math.inf), 1.0, np.zeros(s.horizon),
        )  # fmt: skip

    def reset(self) -> None:
        """Forget the previous episode's solutions."""
        self._warm.clear()

    # --- the fallback -------------------------------------------------------------

    def solve(self, inp: MonitorInput) -> FallbackResult:
        """The best admissible-looking plan, its alternatives; or the emergency law."""
        start = time.perf_counter()
        try:
            return self._solve(inp, start)
        except Exception as error:  # the fallback must always return
            return self._emergency(inp, f"fallback failed: {type(error).__name__}: {error}", start)

    def _solve(self, inp: MonitorInput, start: float) -> FallbackResult:
        if not (physical_state_is_finite(inp) and math.isfinite(inp.time)):
            return self._emergency(inp, "non-finite input", start)
        s, road = self.settings, self.mission.road
        lane = int(lane_index(inp.y, road.lane_width, road.lanes))
        desired = self.lanes.desired(inp.x, lane, inp.visited)
        later = self.steps_per_period if self.steps_per_period < s.horizon else s.horizon
        neighbours = _Neighbours(self, inp, lane)
        candidates, iterations, failures = [], 0, []
        for plan in self.lanes.candidates(lane, desired, later):
            candidate = self._optimise(inp, plan, desired, neighbours)
            iterations += candidate.solution.iterations
            if not candidate.solution.success:
                failures.append(f"{plan.label}: {candidate.solution.status}")
            candidates.append(candidate)
            if sum(c.admissible for c in candidates) >= s.plans:
                break  # later plans rank lower (they end further from the lane wanted)
            if time.perf_counter() - start > s.deadline:
                took = 1e3 * (time.perf_counter() - start)
                return self._emergency(
                    inp, f"deadline {1e3 * s.deadline:g} ms overrun (took {took:.1f} ms)", start,
                    iterations,
                )  # fmt: skip
        if failures and len(failures) == len(candidates):
            return self._emergency(inp, "solver failed: " + "; ".join(failures), start, iterations)
        admissible = sorted(
            (c for c in candidates if c.admissible),
            key=lambda c: c.cost,
        )
        if not admissible:
            least = min(c.violation for c in candidates)
            return self._emergency(
                inp, f"no lane plan meets the constraints (least violation {least:.3g} m)",
                start, iterations,
            )  # fmt: skip
        for c in admissible:
            key = (c.plan.target - c.plan.start, c.plan.change_at > 0)
            self._warm[key] = c.solution.speeds
        elapsed = time.perf_counter() - start
        results = [self._result(c, iterations, elapsed) for c in admissible]
        return _with_alternatives(results[0], tuple(results[1:]))

    def _optimise(
        self, inp: MonitorInput, plan: LanePlan, desired: int, neighbours: _Neighbours
    ) -> _Candidate:
        """Solve the speed problem along `plan` and check its exact rollout.

        Which rows hold depends on the lateral path, which depends a little on the
        speeds: the rows are taken from the rollout of the guess, and once more from
        the rollout of the solution when that changes them (at most two solves).
        """
        s = self.settings
        speeds = self._guess(plan, inp.speed)
        states = self._roll(inp, plan, speeds)
        rows = _Rows(self, inp, plan, states, neighbours)
        scale = self.mission.road.speed_limit * self.checked_steps * s.step
        held = inp.target_speed if math.isfinite(inp.target_speed) else inp.speed
        iterations = 0
        for _ in range(2):
            params = self.problem.parameters(
                inp.x, inp.speed, held, scale, rows.cosines(states), rows.bound.T,
                rows.lowest.T, rows.side,
            )  # fmt: skip
            solution = self.problem.solve(params, rows.lbg, rows.ubg, self._speed_cap(), speeds)
            iterations += solution.iterations
            if not solution.success:
                break
            speeds = solution.speeds
            states = self._roll(inp, plan, speeds)
            after = _Rows(self, inp, plan, states, neighbours)
            same = np.array_equal(after.lbg, rows.lbg) and np.array_equal(after.ubg, rows.ubg)
            rows = after
            if same:
                break
        solution = dataclasses.replace(solution, iterations=iterations)
        violation = math.inf
        if solution.success:
            violation = rows.violation(states, solution.speeds, inp.speed)
        lane_cost = s.lane_weight * abs(plan.target - desired) + 0.01 * (plan.change_at > 0)
        return _Candidate(plan, solution, states, violation, solution.cost + lane_cost)

    def _guess(self, plan: LanePlan, speed: float) -> np.ndarray:
        n = self.settings.horizon
        previous = self._warm.get((plan.target - plan.start, plan.change_at > 0))
        if previous is None:
            return np.full(n, speed)
        shift = self.steps_per_period
        shifted = np.concatenate([previous[shift:], np.full(shift, previous[-1])])[:n]
        return shifted

    def _roll(self, inp: MonitorInput, plan: LanePlan, speeds: np.ndarray) -> np.ndarray:
        """The exact frames of `plan` with `speeds`, (N·m, 5) (a copy)."""
        m = self.frames_per_step
        self._state[:] = (inp.x, inp.y, inp.heading, inp.speed, inp.fuel)
        for k in range(self.checked_steps):
            speed = speeds[min(k, len(speeds) - 1)]
            self._commands[k * m : (k + 1) * m] = (plan.lane_at(k), speed)
        self._evaluate()
        return self._frames.copy()

    def _speed_cap(self) -> float:
        return min(self.mission.road.speed_limit, self.config.bicycle.max_speed)

    def _result(self, c: _Candidate, iterations: int, elapsed: float) -> FallbackResult:
        m = self.frames_per_step
        commands = tuple(
            Command(c.plan.lane_at(k), float(v)) for k, v in enumerate(c.solution.speeds)
        )
        plan = CommandPlan(commands, m)
        return FallbackResult(
            commands[0], plan=plan, predicted=c.states[m - 1 :: m][: len(commands)].copy(),
            cost=c.cost,
            iterations=iterations, elapsed=elapsed,
            diagnostics={"slack": c.solution.slack, "violation": c.violation,
                         "target_lane": float(c.plan.target), "change_at": float(c.plan.change_at)},
        )  # fmt: skip

    def _emergency(
        self, inp: MonitorInput, cause: str, start: float, iterations: int = 0
    ) -> FallbackResult:
        return FallbackResult(
            self.emergency.command(inp), status="emergency", cause=cause,
            iterations=iterations, elapsed=time.perf_counter() - start,
        )  # fmt: skip


def _with_alternatives(best: FallbackResult, rest: tuple[FallbackResult, ...]) -> FallbackResult:
    return FallbackResult(
        best.command, plan=best.plan, predicted=best.predicted, cost=best.cost,
        iterations=best.iterations, elapsed=best.elapsed, diagnostics=best.diagnostics,
        alternatives=rest,
    )  # fmt: skip


class _Rows:
    """Which rows of the speed problem hold at each step along one lane plan, and their
    bounds; the same rows checked on an exact rollout with numpy (`violation`)."""

    def __init__(
        self, fallback: MPCFallback, inp: MonitorInput, plan: LanePlan, frames: np.ndarray,
        neighbours: _Neighbours,
    ) -> None:
        mission, s = fallback.mission, fallback.settings
        road, car, limits = mission.road, mission.vehicle, mission.platform
        n, m = fallback.checked_steps, fallback.frames_per_step
        self.fallback, self.plan, self.m, self.n = fallback, plan, m, n
        self.frame_dt = fallback.config.frame_dt
        self.inp = inp
        ends = frames[m - 1 :: m]
        picked = neighbours.of(plan)
        self.side = neighbours.side[picked]
        self.bound = neighbours.bound[:, picked]
        """a_ik as (N, slots)."""
        self.lowest = neighbours.lowest[:, picked]
        oy = neighbours.y[picked]
        reach = neighbours.reach
        ey = ends[:, 1][:, None]
        dy = np.abs(oy[None, :] - ey) - (reach + car.width)
        near = dy < limits.gap + s.margin
        lane_now = lane_index(ends[:, 1], road.lane_width, road.lanes)
        targets = np.array([plan.lane_at(k) for k in range(n)])
        band = road.lane_width / 2 + car.width / 2
        centre = np.minimum(
            np.abs(oy[None, :] - lane_now[:, None] * road.lane_width),
            np.abs(oy[None, :] - targets[:, None] * road.lane_width),
        )
        counted = (centre < band + reach) & (self.side[None, :] > 0)
        self.cap = self._caps(ends, lane_now)
        self.need = self._need()
        rows = rows_per_step(SLOTS)
        lbg = np.full((n, rows), -math.inf)
        ubg = np.full((n, rows), math.inf)
        lbg[:, 0], ubg[:, 0] = -s.max_braking, s.max_acceleration
        lbg[:, 1 : 1 + SLOTS] = np.where(near, car.length + limits.gap + s.margin, -math.inf)
        lbg[:, 1 + SLOTS : 1 + 2 * SLOTS] = np.where(counted, s.margin, -math.inf)
        ubg[:, -1] = self.cap
        self.lbg = np.concatenate([lbg.ravel(), [self.need]])
        self.ubg = np.concatenate([ubg.ravel(), [math.inf]])
        # The QP keeps `margin` to every position row, which absorbs the difference
        # between its linear model and the exact rollout; the rollout is held to the
        # stated rows themselves (acceleration rows exactly, to solver precision).
        slack = np.full((n, rows), s.margin)
        slack[:, 0] = 1e-6
        self.tolerance = np.concatenate([slack.ravel(), [s.margin]])
        self.length, self.time_gap = car.length, limits.ttc

    def _caps(self, ends: np.ndarray, lane_now: np.ndarray) -> np.ndarray:
        """x̄_k: the centre stays short of restricted regions the footprint would overlap,
        and of a checkpoint window's end until the checkpoint's lane is reached."""
        f, mission = self.fallback, self.fallback.mission
        road, car, margin = mission.road, mission.vehicle, f.settings.margin
        cap = np.full(self.n, math.inf)
        low, high = ends[:, 1] - car.width / 2 - margin, ends[:, 1] + car.width / 2 + margin
        for region in mission.restricted:
            top = region.lanes[0] * road.lane_width - road.lane_width / 2
            bottom = region.lanes[1] * road.lane_width + road.lane_width / 2
            overlaps = (high > top) & (low < bottom)
            if self.inp.x < region.start:
                cap = np.where(overlaps, np.minimum(cap, region.start - margin), cap)
        checkpoint = f.lanes.next_checkpoint(self.inp.x, self.inp.visited)
        if checkpoint is not None and self.plan.target == checkpoint.lane:
            outside = lane_now != checkpoint.lane
            cap = np.where(outside, np.minimum(cap, checkpoint.end - margin), cap)
        return cap

    def _need(self) -> float:
        """x_need: how far the plan must get so that, at the speed limit after it, the goal
        fits the time budget and every unvisited checkpoint its deadline."""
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
        moved = np.diff(x)
        moving = np.abs(v) > 1e-9
        c = np.where(moving, moved / np.where(moving, v, 1.0) / self.frame_dt, 1.0)
        return c.reshape(self.n, self.m).T

    def violation(self, frames: np.ndarray, speeds: np.ndarray, v0: float) -> float:
        """The largest amount by which an active row fails on the exact rollout, beyond the
        QP's margin, m (0: none)."""
        ends = frames[self.m - 1 :: self.m]
        x, v = ends[:, 0], ends[:, 3]
        starts = np.concatenate([[v0], ends[:-1, 3]])
        rows = np.empty((self.n, rows_per_step(SLOTS)))
        held = speeds[np.minimum(np.arange(self.n), len(speeds) - 1)]
        rows[:, 0] = (held - starts) / self.fallback.config.gains.tau_acc
        rows[:, 1 : 1 + SLOTS] = self.side[None, :] * (self.bound - x[:, None])
        rows[:, 1 + SLOTS : 1 + 2 * SLOTS] = (
            self.bound - x[:, None] - self.length - self.time_gap * (v[:, None] - self.lowest)
        )
        rows[:, -1] = x
        values = np.concatenate([rows.ravel(), [x[-1]]])
        short = np.maximum(self.lbg - self.tolerance - values, 0.0)
        over = np.maximum(values - self.ubg - self.tolerance, 0.0)
        short[-1] = 0.0  # the budget's progress row is soft: a late plan can still be the best
        return max(float(np.max(np.maximum(short, over))), self._off_road(frames))

    def _off_road(self, frames: np.ndarray) -> float:
        """How far the footprint leaves the road on `frames`, m, for an ego that starts on
        it (0 otherwise: a plan cannot undo where the ego already is)."""
        road, car = self.fallback.mission.road, self.fallback.mission.vehicle
        left, right = -road.lane_width / 2, (road.lanes - 1) * road.lane_width + road.lane_width / 2

        def margin(y: np.ndarray) -> np.ndarray:
            return np.minimum(y - car.width / 2 - left, right - (y + car.width / 2))

        if float(margin(np.array([self.inp.y]))[0]) < 0:
            return 0.0
        return float(max(0.0, -np.min(margin(frames[:, 1]))))


class _Neighbours:
    """The leader and the follower in the ego's lane and its two neighbours, with their
    reachable bounds at the end of every planned step (computed once per solve); slot
    `EMPTY` is a vehicle parked far ahead, whose rows never hold."""

    EMPTY = 0

    def __init__(self, fallback: MPCFallback, inp: MonitorInput, lane: int) -> None:
        road, s = fallback.mission.road, fallback.settings
        others = inp.others
        lanes = lane_index(others.y, road.lane_width, road.lanes) if len(others) else np.zeros(0)
        index: list[int] = []
        sides: list[float] = [1.0]
        self.slots: dict[int, list[int]] = {}
        for near in (lane - 1, lane, lane + 1):
            in_lane = np.flatnonzero(lanes == near)
            ahead = in_lane[others.x[in_lane] > inp.x]
            behind = in_lane[others.x[in_lane] <= inp.x]
            slots = []
            for group, side, pick in ((ahead, 1.0, np.argmin), (behind, -1.0, np.argmax)):
                if group.size:
                    index.append(int(group[pick(others.x[group])]))
                    sides.append(side)
                    slots.append(len(index))
            self.slots[near] = slots
        times = (np.arange(fallback.checked_steps) + 1) * s.step
        x = np.concatenate([[_FAR], others.x[index]])
        y = np.concatenate([[-_FAR], others.y[index]])
        vx = np.concatenate([[0.0], others.vx[index]])
        chosen = OtherVehicles(x, y, vx, vx, np.zeros_like(x), np.zeros(x.shape, dtype=int))
        sets = reachable_sets(chosen, times, road.speed_limit, fallback.traffic)
        self.side = np.array(sides)
        """+1 ahead, −1 behind, per slot."""
        self.bound = np.where(self.side[None, :] > 0, sets.x_low, sets.x_high)
        """Position bound per step and slot, (N, slots): lowest ahead, highest behind."""
        self.lowest = sets.speed_low
        """Lowest speed per step and slot, m/s."""
        self.y = y
        self.reach = fallback.traffic.lateral_reach(times)[:, None]

    def of(self, plan: LanePlan) -> np.ndarray:
        """The `SLOTS` slots the speed problem constrains along `plan`."""
        picked = [slot for lane in dict.fromkeys((plan.start, plan.target))
                  for slot in self.slots.get(lane, [])]
        return np.array(picked + [self.EMPTY] * (SLOTS - len(picked)), dtype=int)
