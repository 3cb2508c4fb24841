"""The successor-safe decision written straightforwardly in numpy: benchmark baseline and twin.

`NumpyReferenceMonitor` makes the decision of `rtaa.monitor.successor` (same
Algorithm 1, same S_p and S_m, same in-between entry frames; `decide` and
`check_plan`) without CasADi:
the ego's frames come from the numpy model (`rtaa.model.reference`, one lane
per period toward u_nom's lane and its speed clipped to [0, 40] m/s, as the
world executes a command), the
reachable sets from `rtaa.model.reachable`, S_p from
`rtaa.monitor.admissible.platform_values`, and the entry frames from the region
atoms' own ``holds``. `bench/monitor_cost.py` times it beside the compiled
monitor; the tests require both to decide alike.
"""

from __future__ import annotations

import math
import time

import numpy as np
import numpy.typing as npt

from rtaa.model.command import Command, CommandPlan, executable_lane
from rtaa.model.compiled import model_config
from rtaa.model.lanes import lane_of
from rtaa.model.platform import lane_index
from rtaa.model.reachable import TrafficBounds, traffic_bounds, ttc_sets
from rtaa.model.reference import reference_frame
from rtaa.model.state import MonitorInput, input_is_finite
from rtaa.monitor.admissible import (
    MissionAdmissibility,
    PlatformValues,
    platform_values,
    predicted_sets,
    region_atoms,
)
from rtaa.monitor.base import Decision, Violation
from rtaa.spec.formula import Sample
from rtaa.spec.mission import Mission

__all__ = ["NumpyReferenceMonitor"]

Array = npt.NDArray[np.float64]


class NumpyReferenceMonitor:
    """Algorithm 1 in plain numpy; `checks_platform` / `checks_mission` select the variant."""

    def __init__(
        self,
        mission: Mission,
        horizon: int | None = None,
        traffic: TrafficBounds | str | None = None,
        checks_platform: bool = True,
        checks_mission: bool = True,
    ) -> None:
        self.mission = mission
        self.horizon = mission.monitor.horizon if horizon is None else horizon
        self.traffic = traffic_bounds(traffic)
        self.checks_platform = checks_platform
        self.checks_mission = checks_mission
        self.config = model_config(mission)
        self.admissibility = MissionAdmissibility(mission)
        self.atoms = region_atoms(mission)

    def frames(
        self, inp: MonitorInput, u_nom: Command, plan: CommandPlan | None = None
    ) -> tuple[Array, list[int]]:
        """Every frame of holding u_nom (or of executing `plan`) for H periods, (H·F, 5),
        and the lane each frame drives toward (at most one lane from the lane its
        period starts in, as the world executes it)."""
        config, road = self.config, self.mission.road
        f = config.frames_per_step
        state = np.array([[inp.x, inp.y, inp.heading, inp.speed, inp.fuel]])
        held = CommandPlan.held(u_nom) if plan is None else plan
        rows = held.per_frame(self.horizon * f)
        out, lanes = [], []
        for k in range(self.horizon):
            current = int(lane_of(float(state[0, 1]), road.lane_width, road.lanes))
            for j in range(f):
                target, speed = rows[k * f + j]
                lane = executable_lane(int(target), current, road.lanes)
                speed = min(max(speed, 0.0), config.bicycle.max_speed)
                state, _controls = reference_frame(state, np.array([[lane, speed]]), config)
                out.append(state[0])
                lanes.append(lane)
        return np.array(out), lanes

    def judge(
        self, inp: MonitorInput, u_nom: Command, plan: CommandPlan | None = None
    ) -> tuple[Violation | None, Array | None]:
        """The first violation of Algorithm 1 (None: admissible) and the successors, for
        u_nom held or for `plan` (then u_nom is its first command)."""
        speeds = [c.target_speed for c in (plan.commands if plan is not None else (u_nom,))]
        finite = all(math.isfinite(v) for v in speeds)
        if not (input_is_finite(inp) and finite and math.isfinite(u_nom.target_lane)):
            return Violation("input: a non-finite number", "input", 0, math.nan), None
        state = self.admissibility.state_of(inp) if self.checks_mission else None
        if self.checks_mission and state is None:
            return Violation("input: mission state", "input", 0, math.nan), None
        f, road = self.config.frames_per_step, self.mission.road
        frames, held = self.frames(inp, u_nom, plan)
        successors = frames[f - 1 :: f]
        values = self._platform(inp, frames, held)
        margins = values.margins(self.mission)
        names = values.predicates(margins.shape[0])
        # S_p at every frame: the first violated frame, reported at its period's k.
        violated = ~(margins >= 0)
        frame = int(np.argmax(violated.any(axis=0))) if violated.any() else len(frames)
        platform_k = frame // f + 1 if self.checks_platform and frame < len(frames) else 0
        lanes = lane_index(successors[:, 1], road.lane_width, road.lanes)
        previous = np.array([inp.x, inp.y, inp.heading, inp.speed, inp.fuel])
        for k in range(1, self.horizon + 1):
            if k == platform_k:
                row = int(np.argmax(violated[:, frame]))
                return Violation(names[row], "S_p", k, float(margins[row, frame])), successors
            if state is None:
                continue
            gap, ttc = float(values.gap[k * f - 1]), float(values.ttc[k * f - 1])
            period = frames[(k - 1) * f : k * f]
            ended = False
            for entry in self._entries(inp, k, previous, period, gap, ttc):
                state = self.admissibility.automaton.step(state, entry)
                ended = ended or self.admissibility.succeeded(state)
            s = successors[k - 1]
            sample = Sample(inp.time + k * f * self.config.frame_dt, float(s[0]), int(lanes[k - 1]),
                            float(s[1]), float(s[3]), gap, ttc, float(s[4]))
            state = self.admissibility.automaton.step(state, sample)
            if ended or self.admissibility.succeeded(state):
                # The episode ends in success there: S_m is not judged after it (S_p,
                # as in the compiled monitor, still is at every frame).
                state = None
                continue
            violation = self.admissibility.violation(state, sample, k)
            if violation is not None:
                return violation, successors
            previous = period[-1]
        return None, successors

    def _platform(self, inp: MonitorInput, frames: Array, lanes: list[int]) -> PlatformValues:
        """S_p quantities at every frame against the traffic model's sets."""
        config, bounds = self.config, self.traffic
        times = config.frame_dt * np.arange(1, len(frames) + 1)
        sets = predicted_sets(self.mission, inp, times, bounds, config.step_duration)
        speeds = np.concatenate([[inp.speed], frames[:, 3]])
        sets = sets.braked_by(-np.diff(speeds) / config.frame_dt, bounds)
        rss = bounds.ego_response(config.gains.tau_acc)
        judged = ttc_sets(inp.others, times, self.mission.road.speed_limit, bounds,
                          config.step_duration)
        x, y, speed = frames[:, 0], frames[:, 1], frames[:, 3]
        held = np.array(lanes, dtype=float)
        return platform_values(self.mission, x, y, speed, held, sets, rss, judged)

    def _entries(
        self, inp: MonitorInput, k: int, previous: Array, period: Array, gap: float, ttc: float
    ) -> list[Sample]:
        """Samples of the frames of period k (not its last) at which the ego enters a
        region atom, in time order."""
        road, f, dt = self.mission.road, self.config.frames_per_step, self.config.frame_dt

        def sample(g: int, row: Array) -> Sample:
            lane = int(lane_index(row[1], road.lane_width, road.lanes))
            return Sample(inp.time + (g + 1) * dt, float(row[0]), lane, float(row[1]),
                          float(row[3]), gap, ttc, float(row[4]))

        rows = [previous, *period]
        found: set[int] = set()
        for atom in self.atoms:
            held = [atom.holds(sample(0, row)) for row in rows]
            for j in range(f - 1):
                if held[j + 1] and not held[j]:
                    found.add(j)
                    break
        return [sample((k - 1) * f + j, period[j]) for j in sorted(found)]

    def check_plan(self, inp: MonitorInput, plan: CommandPlan) -> Decision:
        """The plan check `SuccessorSafeMonitor.check_plan` would make, in numpy."""
        start = time.perf_counter()
        violation, successors = self.judge(inp, plan.first, plan)
        elapsed = time.perf_counter() - start
        return Decision(violation is None, plan.first, violation, successors, elapsed)

    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        """The decision `rtaa.monitor.successor` would make, computed in numpy."""
        start = time.perf_counter()
        violation, successors = self.judge(inp, u_nom)
        elapsed = time.perf_counter() - start
        return Decision(violation is None, u_nom, violation, successors, elapsed)

