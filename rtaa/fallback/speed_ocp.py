"""The MPC fallback's optimal-control problem: a speed profile along one lane plan.

Given a lane plan (`rtaa.fallback.lane_plans`), the fallback chooses the target
speed u_k of each of its N steps of δ seconds (m = δ·f simulation frames
each). Along a lane plan the ego's longitudinal motion under the world's
tracking law is linear in (x, v, u): at every frame

    v_{f+1} = v_f + dt · (u_k − v_f) / τ_acc,      x_{f+1} = x_f + c_f · v_f · dt,

with c_f = cos(heading_f + β_f) read off the shared model's exact rollout of
the plan (`VehicleModel.frame_rollout`) — the path–speed decomposition that
motion planners use for on-road driving (the path fixed by the lane plan, the
speed optimised on it). So the problem is a quadratic program, solved with
`nlpsol` (``sqpmethod`` over the DAQP active-set QP solver by default: one SQP
iteration solves a QP; over qpOASES, or ``ipopt``, for comparison), built once
per (N, m, vehicle slots):

    min   −w_p · (x_N − x_0) / (v_lim · N δ)                       progress
          + w_c · Σ_k (u_k − u_{k−1})²                             comfort
          + Σ_k (w_1 s_k + w_2 s_k²) + (w_1 s_T + w_2 s_T²)/100       soft constraints
    s.t.  0 ≤ u_k ≤ v_max,  s_k ≥ 0
          a_min ≤ (u_k − v_k) / τ_acc ≤ a_max                      (hard) a car can drive it
          side_i · (a_ik − x_k) + s_k ≥ L + gap                    S_p gap, vehicle i
          a_ik − x_k − L − τ · (v_k − b_ik) + s_k ≥ 0              S_p TTC, leader i
          x_k − s_k ≤ x̄_k                                          restricted / checkpoint
          x_T + s_T ≥ x_need                                       budget and deadline

with weights (w_p, w_c, w_1, w_2) = (3, 0.02, 10³, 10²): 1 m/s more over a
4 s check at a 25 m/s limit is worth 3 · 4 / 100 = 0.12, more than the comfort
it costs unless it comes as a jump of more than about 2.4 m/s in one step
(0.02 · 2.4² ≈ 0.12); a metre of slack outweighs any progress. Here x_k, v_k
are the state at the end of step k, a_ik the position bound of vehicle i there
(the lowest for a leader, the highest for a follower, from the monitor's
traffic model) and b_ik a leader's lowest speed. Which rows hold at
which step — a vehicle that laterally overlaps the ego's path, a region the
ego's footprint would enter, a checkpoint whose lane is not yet reached — is
decided from the exact rollout and given as the rows' bounds (−inf: inactive),
so one compiled problem serves every plan and every state. The slacks make the
problem always feasible; a plan that needs them is not used (the caller checks
every row on the exact rollout with numpy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from rtaa.errors import UnknownName
from rtaa.model.predictor import bind_buffers

__all__ = ["SpeedProblem", "SpeedSolution", "rows_per_step"]


def rows_per_step(slots: int) -> int:
    """Constraint rows per step, in this order: acceleration, the gap row of each
    vehicle slot, the TTC row of each slot, the position cap."""
    return 2 + 2 * slots


@dataclass(frozen=True)
class SpeedSolution:
    """One solve of the speed problem."""

    speeds: np.ndarray
    """u_k, the planned target speed of each step, m/s, shape (N,)."""
    slack: float
    """The largest slack used, m (0: every active row held in the QP's model)."""
    cost: float
    """The objective value."""
    iterations: int
    """Solver iterations."""
    success: bool
    """The solver reported success."""
    status: str
    """The solver's return status."""


class SpeedProblem:
    """The speed QP of the module docstring, built once, solved many times.

    `solve` takes the parameters in the layout `parameters` documents and the
    rows' bounds; it never raises for a failed solve (`SpeedSolution.success`).
    """

    def __init__(
        self,
        steps: int,
        frames_per_step: int,
        slots: int,
        frame_dt: float,
        tau_acc: float,
        length: float,
        time_gap: float,
        solver: str = "daqp",
        max_iterations: int = 10,
        weights: tuple[float, float, float, float] = (3.0, 0.02, 1e3, 1e2),
        hold: int = 0,
    ) -> None:
        self.steps, self.frames_per_step, self.slots = steps, frames_per_step, slots
        self.hold = hold
        """Steps after the N planned ones over which the last target speed is held and
        the rows still hold: the plan must stay admissible as long as it is checked."""
        self.solver_name = solver
        n, m, k_slots = steps, frames_per_step, slots
        total = n + hold
        u, s = ca.SX.sym("u", n), ca.SX.sym("s", total + 1)
        x0, v0, u_prev, scale = (ca.SX.sym(name) for name in ("x0", "v0", "u_prev", "scale"))
        c = ca.SX.sym("c", m, total)
        bound = ca.SX.sym("bound", k_slots, total)
        lowest = ca.SX.sym("lowest", k_slots, total)
        side = ca.SX.sym("side", k_slots)
        w_p, w_c, w_1, w_2 = weights
        x, v, rows = x0, v0, []
        cost = ca.SX(0)
        for k in range(total):
            target = u[min(k, n - 1)]
            rows.append((target - v) / tau_acc)
            for f in range(m):
                x = x + c[f, k] * v * frame_dt
                v = v + frame_dt * (target - v) / tau_acc
            for i in range(k_slots):
                rows.append(side[i] * (bound[i, k] - x) + s[k])
            for i in range(k_slots):
                rows.append(bound[i, k] - x - length - time_gap * (v - lowest[i, k]) + s[k])
            rows.append(x - s[k])
            cost += w_1 * s[k] + w_2 * s[k] ** 2
            if k < n:
                previous = u[k - 1] if k else u_prev
                cost += w_c * (u[k] - previous) ** 2
        rows.append(x + s[total])
        # The progress row is a preference, not a safety row: its slack costs a hundredth,
        # so no cap or gap is given up for it.
        cost += (w_1 * s[total] + w_2 * s[total] ** 2) / 100 - w_p * (x - x0) / scale
        parameters = ca.vertcat(
            x0, v0, u_prev, scale, ca.vec(c), ca.vec(bound), ca.vec(lowest), side
        )
        nlp = {"x": ca.vertcat(u, s), "p": parameters, "f": cost, "g": ca.vertcat(*rows)}
        plugin, options = _solver(solver, max_iterations)
        self.solver = ca.nlpsol("speed_ocp", plugin, nlp, options)  # type: ignore[arg-type]
        """The `nlpsol` Function."""
        self.rows = ca.vertcat(*rows).shape[0]
        """Constraint rows: `rows_per_step(slots)` per step (N + hold) and the terminal one."""
        # Evaluated on buffers bound once (no conversion per call): inputs x0, p, lbx,
        # ubx, lbg, ubg, lam_x0, lam_g0; outputs x, f, g, lam_x, lam_g, lam_p.
        variables, n_params = n + total + 1, parameters.shape[0]
        self.parameter_size = n_params
        """Length of the parameter vector (`parameters`)."""
        self._inputs = [np.zeros(size) for size in (
            variables, n_params, variables, variables, self.rows, self.rows, variables, self.rows,
        )]  # fmt: skip
        self._outputs = [np.zeros(size) for size in (
            variables, 1, self.rows, variables, self.rows, n_params,
        )]  # fmt: skip
        self._inputs[3][n:] = math.inf  # slacks are unbounded above
        self._buffer, self._evaluate = bind_buffers(
            self.solver, tuple(self._inputs), tuple(self._outputs)
        )

    def parameters(
        self,
        x0: float,
        v0: float,
        u_prev: float,
        scale: float,
        cosines: np.ndarray,
        bound: np.ndarray,
        lowest: np.ndarray,
        side: np.ndarray,
    ) -> np.ndarray:
        """The parameter vector: start position and speed, the previous target speed,
        the progress scale (m), c (m, N), vehicle bounds (slots, N), leaders' lowest
        speeds (slots, N), sides (slots,)."""
        return np.concatenate([
            [x0, v0, u_prev, scale], cosines.ravel(order="F"), bound.ravel(order="F"),
            lowest.ravel(order="F"), side,
        ])  # fmt: skip

    def solve(
        self,
        parameters: np.ndarray,
        lbg: np.ndarray,
        ubg: np.ndarray,
        speed_cap: float,
        guess: np.ndarray,
    ) -> SpeedSolution:
        """Solve with the rows' bounds and speeds in [0, speed_cap], from `guess` (N,)."""
        n = self.steps
        start, params, _lbx, ubx, lower, upper = self._inputs[:6]
        start[:n] = np.clip(guess, 0.0, speed_cap)
        start[n:] = 0.0
        params[:] = parameters
        ubx[:n] = speed_cap
        lower[:], upper[:] = lbg, ubg
        try:
            self._evaluate()
        except RuntimeError as error:  # a solver plugin that raises instead of reporting
            return SpeedSolution(guess, math.inf, math.inf, 0, False, f"error: {error}")
        stats = self._buffer.stats()
        w, cost = self._outputs[0], self._outputs[1]
        status = str(stats.get("return_status", ""))
        return SpeedSolution(
            speeds=w[:n].copy(),
            slack=float(np.max(w[n:])),
            cost=float(cost[0]),
            iterations=int(stats.get("iter_count", 0)),
            success=bool(stats.get("success", False)) or status in _CONVERGED,
            status=status,
        )


_CONVERGED = frozenset({"Search_Direction_Becomes_Too_Small"})
"""sqpmethod statuses that mean "converged" on a QP: the first iteration solves the QP;
a second one finds no step left to take (its KKT residual sat just above the
tolerance). The caller checks every row of the plan on the exact rollout anyway."""


def _solver(name: str, max_iterations: int) -> tuple[str, dict[str, object]]:
    """nlpsol plugin and options: ``daqp`` or ``qpoases`` (sqpmethod over that QP
    solver), or ``ipopt``."""
    common: dict[str, object] = {"expand": True, "print_time": False, "calc_lam_p": False}
    if name == "ipopt":
        ipopt = {
            "print_level": 0, "sb": "yes", "tol": 1e-8, "max_iter": max_iterations * 10,
            "hessian_constant": "yes", "jac_c_constant": "yes", "jac_d_constant": "yes",
        }  # fmt: skip
        return "ipopt", {**common, "ipopt": ipopt}
    if name in ("daqp", "qpoases"):
        qp: dict[str, object] = {"error_on_fail": False}
        if name == "qpoases":
            qp.update(printLevel="none", sparse=False)
        return "sqpmethod", {
            **common, "qpsol": name, "qpsol_options": qp, "max_iter": max_iterations,
            "print_header": False, "print_iteration": False, "print_status": False,
            "error_on_fail": False, "tol_pr": 1e-6, "tol_du": 1e-6,
        }  # fmt: skip
    raise UnknownName("speed-problem solver", name, ("daqp", "qpoases", "ipopt"), "known")
