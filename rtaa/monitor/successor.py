"""The successor-safe monitor (the paper's Algorithm 1) and its two diagnostic variants.

`SuccessorSafeMonitor` (``"rtaa"``) judges u_nom at (x_t, z_t) exactly as
Algorithm 1 does: for k = 1..H it predicts x̂_{t+k} (u_nom held, as the world
holds it), updates ẑ_{t+k} by stepping the mission automaton, and rejects at the
first successor outside S_p ∩ S_m; otherwise it accepts. It only judges: the
assurance loop (`rtaa.assurance`) runs the fallback on a rejection, and checks
the fallback's plan with `check_plan` — the same S_p ∩ S_m over the same H
successors, the plan's commands set frame by frame as the world sets them.

- S_p at x̂_{t+k}: against the other vehicles' reachable sets
  (`rtaa.model.reachable`), worst case (`rtaa.monitor.admissible`).
- ẑ_{t+k}: the automaton reads the Sample of x̂_{t+k} (time t + kΔ, position,
  lane from y, y, speed, worst-case gap and TTC, fuel), preceded by the Sample
  of every frame in the period at which the ego enters a checkpoint, the goal or
  a restricted region (`rtaa.monitor.kernel`): a stretch shorter than one
  period's travel is not jumped over. Those in-between Samples carry the gap
  and TTC of x̂_{t+k}.
- S_m at (x̂_{t+k}, ẑ_{t+k}): no rejecting component, and the feasibility lower
  bound from the successor fits (remaining checkpoints: those ẑ has not visited).
- At one k, S_p is reported before S_m.
- u_nom is predicted as the world executes it: its speed clipped to [0, 40 m/s],
  its lane approached at most one lane per period.

Variants, same code with flags: ``"platform-only"`` predicts H successors and
checks S_p only; ``"current-state"`` checks only (x_t, z_t) against S_m, with
no prediction.

Fail-safe: a NaN or inf anywhere in the input or the command, a mission state
that is missing (with rules), foreign or malformed (a location its component
lacks, a register that is not finite), or any exception inside the monitor
rejects with a Violation in region "input"; it never accepts.
"""

from __future__ import annotations

import math
import time
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from rtaa.errors import ConfigError
from rtaa.model.command import Command, CommandPlan
from rtaa.model.compiled import model_config
from rtaa.model.platform import lane_index
from rtaa.model.reachable import TrafficBounds, traffic_bounds
from rtaa.model.state import MonitorInput, input_is_finite
from rtaa.monitor.admissible import (
    CHECKED_PREDICATES,
    MissionAdmissibility,
    platform_limits,
    reads_traffic,
)
from rtaa.monitor.base import Decision, Monitor, TrafficOptions, Violation, register_monitor
from rtaa.monitor.kernel import AdmissibilityKernel, region_slots
from rtaa.monitor.mission_kernel import MissionKernel, mission_function
from rtaa.monitor.validate import reject_malformed
from rtaa.spec.automaton import MissionState
from rtaa.spec.formula import Sample
from rtaa.spec.mission import Mission

__all__ = ["CurrentStateMonitor", "PlatformOnlyMonitor", "SuccessorSafeMonitor"]


_clock = time.perf_counter


def _input_violation(what: str) -> Violation:
    return Violation(f"input: {what}", "input", 0, math.nan)


class _FailSafeMonitor(Monitor):
    """A monitor of the mission's S_m whose every error rejects: what the three variants
    share (the fail-safe wrapper around `_judge`, and S_m)."""

    def __init__(self, mission: Mission) -> None:
        super().__init__(mission)
        self.admissibility = MissionAdmissibility(mission)
        """S_m of the mission: its automaton and feasibility bound."""

    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        """Accept u_nom, or reject it with its first violation."""
        if (malformed := reject_malformed(inp, u_nom, self.mission)) is not None:
            return malformed
        return self._decision(inp, u_nom, None)

    def _decision(self, inp: MonitorInput, u_nom: Command, plan: CommandPlan | None) -> Decision:
        """The fail-safe wrapper around `_judge`: any error rejects."""
        start = _clock()
        successors: npt.NDArray[np.float64] | None = None
        try:
            violation, successors = self._judge(inp, u_nom, plan)
        except Exception as error:  # fail-safe: an error must never accept
            violation = _input_violation(f"{type(error).__name__}: {error}")
        elapsed = _clock() - start
        return Decision(violation is None, u_nom, violation, successors, elapsed)

    def _judge(
        self, inp: MonitorInput, u_nom: Command, plan: CommandPlan | None
    ) -> tuple[Violation | None, npt.NDArray[np.float64] | None]:
        """The first violation of u_nom (or of `plan`, when given) and the successors."""
        raise NotImplementedError

    def _mission_state(self, inp: MonitorInput) -> MissionState | Violation:
        state = self.admissibility.state_of(inp)
        if state is None:
            what = "mission state missing and the rules' history unknown" if (
                inp.mission_state is None) else "mission state is not this mission's"
            return _input_violation(what)
        return state


@register_monitor("rtaa")
class SuccessorSafeMonitor(_FailSafeMonitor):
    """Algorithm 1: reject u_nom at the first predicted successor outside S_p ∩ S_m.

    Options (keyword arguments of `make_monitor`): `horizon` (H, default the
    mission's `monitor.horizon`), `traffic` (`TrafficBounds` of the other
    vehicles, or a name of `TRAFFIC_MODELS`; default `DEFAULT_TRAFFIC`, ``"rss"``), `jit`
    (compile the hot path with the C compiler, default True), `compiled_sm`
    (check S_m with `MissionKernel`, default True; False steps the Python
    automaton and bound at every successor, the reference it is tested against).
    """

    Options = TrafficOptions
    """A run sets its traffic model (`rtaa.monitor.base.monitor_for`)."""
    checks_platform: ClassVar[bool] = True
    """Check S_p at every successor."""
    checks_mission: ClassVar[bool] = True
    """Check S_m at every successor."""

    def __init__(
        self,
        mission: Mission,
        horizon: int | None = None,
        traffic: TrafficBounds | str | None = None,
        jit: bool = True,
        compiled_sm: bool = True,
    ) -> None:
        super().__init__(mission)
        horizon = mission.monitor.horizon if horizon is None else horizon
        if not (isinstance(horizon, int) and horizon >= 1):
            raise ConfigError(f"monitor horizon must be an integer ≥ 1, found {horizon!r}")
        self.horizon = horizon
        """H: successors checked."""
        self.traffic = traffic_bounds(traffic)
        """Bounds on what the other vehicles can do."""
        self.jit = jit
        self.compiled_sm = compiled_sm and self.checks_mission
        self.kernel = self._build_kernels(max(mission.traffic.vehicles, 1))
        """The compiled prediction and S_p check (grown when more vehicles appear)."""
        self._max_speed = self.kernel.config.bicycle.max_speed

    # --- Algorithm 1 --------------------------------------------------------------

    def check_plan(self, inp: MonitorInput, plan: CommandPlan) -> Decision:
        """Algorithm 1's S_p ∩ S_m check of executing `plan` from `inp`: the same
        successors, checks and fail-safe as `decide`, with the plan's commands set
        frame by frame (past its end, its last command held)."""
        return self._decision(inp, plan.first, plan)

    def _judge(
        self, inp: MonitorInput, u_nom: Command, plan: CommandPlan | None
    ) -> tuple[Violation | None, npt.NDArray[np.float64] | None]:
        if not math.isfinite(inp.time + inp.target_speed + u_nom.target_speed):
            return _input_violation("a non-finite time, held or nominal speed"), None
        state: MissionState | None = None
        if self.checks_mission:
            found = self._mission_state(inp)
            if isinstance(found, Violation):
                return found, None
            state = found
        kernel = self._kernel_for(len(inp.others))
        # The world clips a command's speed to [0, highway-env's MAX_SPEED]; its lane
        # it executes one lane per period (inside the kernel). z_t for S_m, which runs
        # in the same call when compiled.
        if plan is None:
            speed = min(max(u_nom.target_speed, 0.0), self._max_speed)
            results = kernel.decide(inp, u_nom.target_lane, speed, state)
        else:
            rows = plan.per_frame(self.horizon * kernel.frames_per_step)
            # np.clip keeps a NaN, which the checksum then reports.
            rows[:, 1] = np.clip(rows[:, 1], 0.0, self._max_speed)
            kernel.load_plan(inp, rows, state)
            results = kernel.run()
        first_k, code, checksum, value = results[:4]
        if not math.isfinite(checksum):
            return _input_violation("a non-finite ego, other vehicle or command"), None
        successors = kernel.successors.copy()
        platform_k = int(first_k) if self.checks_platform else 0
        if state is not None:
            last = platform_k - 1 if platform_k else self.horizon
            violation = self._mission_check(kernel, inp, state, last, results[4:])
            if violation is not None:
                return violation, successors
        if not platform_k:
            return None, successors
        predicate = CHECKED_PREDICATES[int(code) - 1]
        margin = value - platform_limits(self.mission)[predicate]
        return Violation(predicate, "S_p", platform_k, margin), successors

    def _mission_check(
        self, kernel: AdmissibilityKernel, inp: MonitorInput, state: MissionState, last: int,
        compiled: tuple[float, ...],
    ) -> Violation | None:
        """The first (x̂_{t+k}, ẑ_{t+k}) ∉ S_m for k ≤ last, or None: from the compiled
        `MissionKernel`'s `compiled` result (`MissionKernel.result_of`) when there is
        one, explained (and in its two uncompiled cases decided) by the Python loop."""
        fast = self.mission_kernel
        if last == 0:
            return None
        if fast is not None:
            first_k, needs_python = fast.result_of(compiled)
            if not needs_python:
                if not 0 < first_k <= last:
                    return None
                violation = self._mission_violation(kernel, inp, state, first_k)
                # The two agree (the tests hold them to it); should they not, reject.
                return violation or Violation("S_m", "S_m", first_k, math.nan)
        return self._mission_violation(kernel, inp, state, last)

    def _mission_violation(
        self, kernel: AdmissibilityKernel, inp: MonitorInput, state: MissionState, last: int
    ) -> Violation | None:
        """ẑ stepped along successors 1..last; the first (x̂, ẑ) ∉ S_m, or None."""
        step, check = self.admissibility.automaton.step, self.admissibility.violation
        succeeded = self.admissibility.succeeded
        frames, dt, t0 = kernel.frames_per_step, kernel.config.frame_dt, inp.time
        steps = kernel.steps.tolist()
        successors = kernel.successors.tolist()
        for k in range(1, last + 1):
            gap, ttc, _margin, lane, entry = steps[k - 1]
            if entry < frames - 1:
                state, ended = self._read_entries(kernel, inp, state, k, gap, ttc)
                if ended:
                    return None  # the episode ends in success: nothing after it counts
            x, y, _heading, speed, fuel = successors[k - 1]
            sample = Sample(t0 + k * frames * dt, x, int(lane), y, speed, gap, ttc, fuel)
            state = step(state, sample)
            if succeeded(state):
                return None
            violation = check(state, sample, k)
            if violation is not None:
                return violation
        return None

    def _read_entries(
        self, kernel: AdmissibilityKernel, inp: MonitorInput, state: MissionState, k: int,
        gap: float, ttc: float,
    ) -> tuple[MissionState, bool]:
        """ẑ after the frames of period k at which the ego enters a region atom, and
        whether the mission succeeded at one of them."""
        frames, dt, road = kernel.frames_per_step, kernel.config.frame_dt, self.mission.road
        entries = sorted({int(f) for f in kernel.events[k - 1].tolist() if f < frames - 1})
        for f in entries:
            g = (k - 1) * frames + f
            x, y, _heading, speed, fuel = kernel.frames[g].tolist()
            lane = int(lane_index(y, road.lane_width, road.lanes))
            sample = Sample(inp.time + (g + 1) * dt, x, lane, y, speed, gap, ttc, fuel)
            state = self.admissibility.automaton.step(state, sample)
            if self.admissibility.succeeded(state):
                return state, True
        return state, False

    def _build_kernels(self, vehicles: int) -> AdmissibilityKernel:
        """The prediction kernel for `vehicles` others, with the mission's S_m in the
        same call when it is compiled."""
        # The successors' gap and TTC are needed exactly only where a rule reads them.
        exact = self.checks_mission and reads_traffic(self.admissibility.automaton)
        config = model_config(self.mission)
        mission_sm = mission_function(
            self.mission, self.horizon, config.frames_per_step, config.frame_dt,
            region_slots(self.mission),
        ) if self.compiled_sm else None
        kernel = AdmissibilityKernel(self.mission, self.horizon, vehicles, self.traffic, self.jit,
                                     exact, mission_sm)
        self.mission_kernel: MissionKernel | None = None
        """S_m compiled into `kernel`'s call; None with `compiled_sm` off or a mission
        with too many checkpoints (S_m is then checked in Python)."""
        if mission_sm is not None:
            self.mission_kernel = MissionKernel(kernel)
        return kernel

    def _kernel_for(self, vehicles: int) -> AdmissibilityKernel:
        if vehicles > self.kernel.slots:
            # More traffic than the mission declared: bigger kernels, built once.
            self.kernel = self._build_kernels(vehicles)
        return self.kernel


@register_monitor("platform-only")
class PlatformOnlyMonitor(SuccessorSafeMonitor):
    """Diagnostic variant: predict H successors as ``"rtaa"`` does, check S_p only.

    Same options as `SuccessorSafeMonitor`; mission progress is never read
    except to refuse non-finite time.
    """

    checks_mission = False


@register_monitor("current-state")
class CurrentStateMonitor(_FailSafeMonitor):
    """Diagnostic variant: check only the current (x_t, z_t) against S_m; no prediction.

    It rejects once the mission is already lost or infeasible, whatever the
    command. It does not predict, so it does not check plans (`check_plan` is None).
    """

    def _judge(
        self, inp: MonitorInput, u_nom: Command, plan: CommandPlan | None
    ) -> tuple[Violation | None, npt.NDArray[np.float64] | None]:
        if not (input_is_finite(inp) and math.isfinite(u_nom.target_lane + u_nom.target_speed)):
            return _input_violation("a non-finite number"), None
        state = self._mission_state(inp)
        if isinstance(state, Violation):
            return state, None
        road = self.mission.road
        lane = int(lane_index(inp.y, road.lane_width, road.lanes))
        sample = Sample(inp.time, inp.x, lane, inp.y, inp.speed, fuel=inp.fuel)
        return self.admissibility.violation(state, sample, 0), None
