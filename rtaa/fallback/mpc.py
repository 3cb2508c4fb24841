"""The MPC fallback (``"mpc"``): restore mission feasibility with an optimal-control plan.

When the monitor rejects u_nom, this fallback plans the next N steps of δ
seconds (the spec's ``fallback mpc { horizon N; step δ }``) as a
`CommandPlan` — a (target lane, target speed) command per step — which the
world executes as planned (its tracking law turns each command into controls at
every frame, as it does for every command) and which the assurance loop checks
with the monitor's own S_p ∩ S_m before it runs.

How the non-convex parts are handled. Lanes are discrete and so are the two
ways around a restricted region or a slow leader; no smooth problem chooses
between them. So the fallback enumerates a few lane plans, best first
(`rtaa.fallback.lane_plans`: all the way to the lane the mission wants, one
lane per decision period; one lane toward it now; one lane a period later;
stay; or stay and the two escapes) and, for each, solves the speed problem of
`rtaa.fallback.speed_ocp` — an OCP over the N target speeds along that plan, a
QP because along a fixed lane plan the tracking law's longitudinal motion is
linear (the path–speed decomposition of on-road motion planners). The mission
enters three ways (`rtaa.fallback.plan_rows`):

- constraints: S_p against every vehicle the monitor's traffic model
  (`Fallback.traffic`) can bring near the plan's path; the ego's centre kept
  short of a restricted region its footprint would overlap, and short of a
  checkpoint window's end until the checkpoint's lane is reached; far enough
  along for the time budget and every deadline (soft); the road's edges: every
  plan's lanes are on the road, and a plan whose footprint leaves the road
  (from a start on it) is not used;
- objective: progress toward the goal, then comfort (smooth target speeds);
- ranking: a plan's cost adds 10 per lane it ends from the lane the mission
  wants, so the checkpoint's lane (or the way out of a restricted lane) comes
  before progress. Plans are tried in that order and the search stops at the
  first `MPCSettings.plans` admissible-looking ones.

The rows hold over every step the monitor checks (H decision periods), the
plan's last command held after its N steps, as the world and the monitor hold
it. Each plan's exact rollout (the shared model, `VehicleModel.frame_rollout`)
is checked row by row with numpy, against every near vehicle, in the QP's four
slots or not; plans whose rows hold are *admissible-looking* and returned best
first (`FallbackResult.alternatives`), and the loop's own check decides. The
mission's temporal rules are not modelled: that check enforces them. When no
plan holds, when the solver fails, or when the solve overruns its deadline, the
result is the emergency law with the cause.

Warm start: each plan starts from its previous solution shifted by the steps
executed since (one decision period), else from the current speed.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from rtaa.errors import ConfigError
from rtaa.fallback.base import Fallback, FallbackResult, physical_state_is_finite, register_fallback
from rtaa.fallback.emergency import EmergencyLaw
from rtaa.fallback.lane_plans import LanePlan, MissionLanes
from rtaa.fallback.plan_rows import SLOTS, PlanRows, Traffic
from rtaa.fallback.speed_ocp import SpeedProblem, SpeedSolution
from rtaa.model.command import Command, CommandPlan
from rtaa.model.compiled import compiled, model_config, shared_model
from rtaa.model.platform import lane_index
from rtaa.model.predictor import bind_buffers
from rtaa.model.reachable import TrafficBounds
from rtaa.model.state import MonitorInput
from rtaa.model.vehicle import frames_per_period
from rtaa.spec.mission import Mission

__all__ = ["MPCFallback", "MPCSettings"]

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
    ttc_margin: float = 0.1
    """Extra time gap kept to leaders, s: the QP's rows hold at its steps, the monitor
    checks TTC at every simulation frame between them (a lane change's mid-step
    frames count the vehicles of both lanes)."""
    held_commands: bool = True
    """Offer the loop, after the optimised plans, the held commands of `_held` (each
    checked by the monitor before it runs) before the emergency law."""
    held_step: float = 2.5
    """Spacing of the held commands' target speeds, m/s."""
    plans: int = 1
    """Admissible-looking plans to find: the best, then alternatives for the loop to
    check should the best fail its check. Lane plans are tried best first, so once
    this many are found the rest are not solved. On 200 rejected states of faulted
    runs (bench/fallback_cost.py) a second plan never passed where the first had
    failed, and cost a QP each: the default is 1."""
    max_acceleration: float = 6.0
    """Largest planned acceleration, m/s² (the physical limit highway-env gives its own
    traffic, `IDMVehicle.ACC_MAX`; the ego's tracking law itself has none)."""
    max_braking: float = 6.0
    """Largest planned braking, m/s²: the traffic's own bound (IDM's clip), so that a
    follower stays responsible for its distance (RSS lets the front vehicle brake by
    at most that; the monitor's responsibility-aware model holds the ego to it). The
    emergency law brakes harder."""

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise ConfigError(f"MPC horizon must be an integer ≥ 1, found {self.horizon!r}")
        for name in ("step", "max_acceleration", "max_braking"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"MPC {name} must be positive, found {getattr(self, name)}")
        for name in ("margin", "ttc_margin"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ConfigError(f"MPC {name} must be finite and ≥ 0, found {value}")
        if not self.deadline >= 0:
            raise ConfigError(f"MPC deadline must be ≥ 0, found {self.deadline} s")
        if self.max_iterations < 0:
            raise ConfigError(f"MPC max_iterations must be ≥ 0, found {self.max_iterations}")
        if not (self.held_step > 0 and math.isfinite(self.held_step)):
            raise ConfigError(f"MPC held_step must be positive, found {self.held_step}")
        if self.plans < 1:
            raise ConfigError(f"MPC plans must be ≥ 1, found {self.plans}")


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

    takes_deadline = True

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
            self.config.gains.tau_acc, car.length, mission.platform.ttc + s.ttc_margin, s.solver,
            s.max_iterations, hold=self.checked_steps - s.horizon,
        )  # fmt: skip
        self._warm: dict[tuple[int, bool], np.ndarray] = {}
        self._held_by_lane: dict[int, tuple[FallbackResult, ...]] = {}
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
        later = self.steps_per_period if self.steps_per_period < s.horizon else None
        traffic = Traffic(self, inp)
        candidates, iterations, failures = [], 0, []
        for plan in self.lanes.candidates(lane, desired, later):
            candidate = self._optimise(inp, plan, desired, traffic)
            iterations += candidate.solution.iterations
            if not candidate.solution.success:
                failures.append(f"{plan.label}: {candidate.solution.status}")
            candidates.append(candidate)
            if time.perf_counter() - start > s.deadline:
                took = 1e3 * (time.perf_counter() - start)
                return self._emergency(
                    inp, f"deadline {1e3 * s.deadline:g} ms overrun (took {took:.1f} ms)", start,
                    iterations,
                )  # fmt: skip
            if sum(c.admissible for c in candidates) >= s.plans:
                break  # the rest are tried only when these are not enough
        if failures and len(failures) == len(candidates):
            return self._emergency(inp, "solver failed: " + "; ".join(failures), start, iterations)
        admissible = sorted(
            (c for c in candidates if c.admissible),
            key=lambda c: c.cost,
        )
        if not admissible:
            least = min(c.violation for c in candidates)
            cause = f"no lane plan meets the constraints (least violation {least:.3g} m)"
            if not s.held_commands:
                return self._emergency(inp, cause, start, iterations)
            held = self._held(lane, desired, cause)
            first = dataclasses.replace(held[0], iterations=iterations,
                                        elapsed=time.perf_counter() - start)
            return _with_alternatives(first, held[1:])  # the loop checks them in order
        held = self._held(lane, desired) if s.held_commands else ()
        for c in admissible:
            key = (c.plan.final - c.plan.start, c.plan.change_at > 0)
            self._warm[key] = c.solution.speeds
        elapsed = time.perf_counter() - start
        results = [self._result(c, iterations, elapsed) for c in admissible]
        return _with_alternatives(results[0], (*results[1:], *held))

    def _held(
        self, lane: int, desired: int, cause: str | None = None
    ) -> tuple[FallbackResult, ...]:
        """The simple plans behind the optimised ones: one command held, toward the lane
        the mission wants first, then the current lane, then the others by distance;
        in each, target speeds from the limit down to 0 (`held_step` apart). The OCP
        models the tracking law's acceleration by a bound and not the fuel, so on a
        tight budget a held command can pass the monitor's check where no plan does.
        Built once per mission and lane; `cause` (why no plan stands before them) is
        set only on that rare path."""
        road = self.mission.road
        if not self._held_by_lane:
            step = self.settings.held_step
            top = min(road.speed_limit, self.config.bicycle.max_speed)
            speeds = [top - i * step for i in range(int(top // step) + 1)]
            if speeds[-1] > 0:
                speeds.append(0.0)
            for j in range(road.lanes):
                self._held_by_lane[j] = tuple(
                    FallbackResult(Command(j, v), status="held",
                                   plan=CommandPlan.held(Command(j, v)))
                    for v in speeds
                )
        order = sorted(range(road.lanes), key=lambda j: (j != desired, j != lane,
                                                         abs(j - desired)))
        held = tuple(r for j in order for r in self._held_by_lane[j])
        if cause is not None:
            held = tuple(dataclasses.replace(r, cause=cause) for r in held)
        return held

    def _optimise(
        self, inp: MonitorInput, plan: LanePlan, desired: int, traffic: Traffic
    ) -> _Candidate:
        """Solve the speed problem along `plan` and check its exact rollout.

        Which rows hold depends on the lateral path, which depends a little on the
        speeds: the rows are taken from the rollout of the guess, and once more from
        the rollout of the solution when that changes them (at most two solves).
        """
        s = self.settings
        speeds = self._guess(plan, inp.speed)
        states = self._roll(inp, plan, speeds)
        rows = PlanRows(self, inp, plan, states, traffic)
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
            after = PlanRows(self, inp, plan, states, traffic)
            same = np.array_equal(after.lbg, rows.lbg) and np.array_equal(after.ubg, rows.ubg)
            rows = after
            if same:
                break
        solution = dataclasses.replace(solution, iterations=iterations)
        violation = math.inf
        if solution.success:
            violation = rows.violation(states, solution.speeds, inp.speed)
        lane_cost = s.lane_weight * abs(plan.final - desired) + 0.01 * (plan.change_at > 0)
        return _Candidate(plan, solution, states, violation, solution.cost + lane_cost)

    def _guess(self, plan: LanePlan, speed: float) -> np.ndarray:
        n = self.settings.horizon
        previous = self._warm.get((plan.final - plan.start, plan.change_at > 0))
        if previous is None:
            return np.full(n, speed)
        shift = self.steps_per_period
        shifted = np.concatenate([previous[shift:], np.full(shift, previous[-1])])[:n]
        return shifted

    def _roll(self, inp: MonitorInput, plan: LanePlan, speeds: np.ndarray) -> np.ndarray:
        """The exact frames of `plan` with `speeds`, (N·m, 5) (a copy)."""
        m = self.frames_per_step
        self._state[:] = (inp.x, inp.y, inp.heading, inp.speed, inp.fuel)
        last = self.settings.horizon - 1
        for k in range(self.checked_steps):
            held = min(k, last)  # past its N steps a plan holds its last command
            self._commands[k * m : (k + 1) * m] = (plan.lane_at(held), speeds[held])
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
                         "target_lane": float(c.plan.final), "change_at": float(c.plan.change_at)},
        )  # fmt: skip

    def _emergency(
        self, inp: MonitorInput, cause: str, start: float, iterations: int = 0
    ) -> FallbackResult:
        return FallbackResult(
            self.emergency.command(inp), status="emergency", cause=cause,
            iterations=iterations, elapsed=time.perf_counter() - start,
        )  # fmt: skip


def _with_alternatives(best: FallbackResult, rest: tuple[FallbackResult, ...]) -> FallbackResult:
    return dataclasses.replace(best, alternatives=rest)
