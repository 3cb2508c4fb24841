"""One rollout of a campaign: run the episode, label what the metrics need, make a record.

`run_rollout` is the unit of work every executor ships: a `RolloutJob` in
(plain, picklable data: the key, the spec's text, the campaign's traffic model
and fault onset), a record out — one JSON object, a line of ``rollouts.jsonl``.
It never raises: a rollout that fails is recorded with its ``error``.

The oracle (`rtaa.sim.oracle`) labels the decisions `rtaa.bench.metrics.Labeller`
asks for, at the decision instant, before the world moves: with H the
rollout's horizon (the spec's for methods that do not predict). The fallback's
deadline is recorded, not enforced (`RunSettings.deadline`), so a record
depends on its key alone, never on the machine's load: ``timing.deadline_misses``
counts the solves that overran the spec's deadline.

A record's fields, besides the key's (its ``spec`` is the file's name,
`SpecSource.name`; see the README for the metrics):
``success``, ``cause``, ``steps``, ``collision``, ``restricted`` (the ego
entered a restricted region), ``platform_violation`` (a collision, leaving the
road, or a decision state outside an S_p limit, measured exactly),
``rejections``, ``fallbacks``, ``emergencies``, ``fault_steps``,
``fallback_calls`` (fallback solves), ``labels`` (oracle calls), ``detection``
(faulted runs: `rtaa.bench.metrics.Detection`), ``frr`` (fault-free runs:
`rtaa.bench.metrics.FalseRejections`), ``error``, and ``timing`` (wall-clock
seconds: ``wall_s``, ``sim_s``, ``monitor_s``, ``fallback_s``, ``oracle_s``;
``cpu_s``, the worker's CPU seconds, which a loaded machine does not inflate;
``deadline_misses``, the fallback solves that overran the spec's deadline, a
wall-clock count too): the only part of a record that differs between two runs.
"""

from __future__ import annotations

import dataclasses
import math
import time
import traceback
from dataclasses import dataclass
from typing import Any, Literal

from rtaa.assurance import AssuredStep
from rtaa.bench.grid import RolloutKey, SpecSource, schedule_class, with_density
from rtaa.bench.methods import Method, lookup_method
from rtaa.bench.metrics import Label, Labeller, Step, detection, false_rejections
from rtaa.model.command import Command
from rtaa.monitor.admissible import gap_limit
from rtaa.sim.oracle import label_command, mission_label
from rtaa.sim.runner import Episode, EpisodeResult, RunSettings
from rtaa.sim.trace import StepRecord
from rtaa.spec.mission import Mission

__all__ = ["TIMING", "RolloutJob", "run_rollout"]

TIMING = "timing"
"""The record's key of its wall-clock timings (left out when records are compared)."""


@dataclass(frozen=True)
class RolloutJob:
    """Everything a worker needs to run one rollout."""

    key: RolloutKey
    source: SpecSource
    traffic: str
    """Traffic model of a predicting monitor."""
    onset: tuple[float, float]
    """Randomized fault onset range, s."""


def _rejected_set(assured: AssuredStep) -> Literal["S_p", "S_m", "input"] | None:
    decision = assured.decision
    if decision.accepted:
        return None
    return "input" if decision.violation is None else decision.violation.region


class _Oracle:
    """Labels, at each decision, what the `Labeller` asks for; times itself."""

    def __init__(self, horizon: int, faulted: bool) -> None:
        self.episode: Episode | None = None
        """The episode it labels in (set once the episode is built)."""
        self.horizon = horizon
        self.labeller = Labeller(faulted)
        self.steps: list[Step] = []
        self.seconds = 0.0

    def __call__(self, command: Command, assured: AssuredStep) -> None:
        assert self.episode is not None  # set before the episode runs
        fault = self.episode.env.last
        faulty = fault is not None and fault.changed
        rejected = _rejected_set(assured)
        label: Label | None = None
        if self.labeller.needs(faulty, rejected):
            start = time.perf_counter()
            world = self.episode.world
            if self.labeller.faulted:
                bad = mission_label(world, command, self.horizon) is not None
            else:
                bad = label_command(world, command, self.horizon).ego_inadmissible
            self.seconds += time.perf_counter() - start
            label = "inadmissible" if bad else "admissible"
            self.labeller.record(label, rejected)
        self.steps.append(Step(len(self.steps), faulty, rejected, label))


def _platform_violation(mission: Mission, result: EpisodeResult) -> bool:
    if result.cause in ("collision", "off-road"):
        return True
    limits, gap = mission.platform, gap_limit(mission)
    return any(r.gap < gap or r.ttc < limits.ttc or r.road_margin < limits.road_margin
               for r in result.records)


def _restricted(result: EpisodeResult) -> bool:
    return result.cause == "restricted entry" or any(
        v.startswith("restricted ") for r in result.records for v in r.violations)


def _times(records: tuple[StepRecord, ...], deadline: float) -> tuple[float, float, int, int]:
    """(monitor s, fallback s, fallback calls, deadline misses) summed over the decisions."""
    monitor = fallback = 0.0
    calls = misses = 0
    for r in records:
        if r.decision is not None and math.isfinite(r.decision.elapsed):
            monitor += r.decision.elapsed
        solve = r.assurance.solve_time if r.assurance is not None else math.nan
        if math.isfinite(solve):
            fallback += solve
            calls += 1
            misses += solve >= deadline
    return monitor, fallback, calls, misses


def _describe(job: RolloutJob, method: Method, mission: Mission | None) -> dict[str, Any]:
    key = job.key
    kind, duration = (None, None)
    spec_h = None
    if mission is not None:
        spec_h = mission.monitor.horizon
        schedule = next((s for s in mission.schedules if s.name == key.schedule), None)
        if schedule is not None:
            kind, duration = schedule_class(schedule)
    horizon = key.horizon if key.horizon is not None else spec_h
    return {
        "id": key.id,
        "method": method.name,
        "label": method.label,
        "kind": method.kind,
        "planner": key.planner,
        "monitor": method.monitor,
        "fallback": method.fallback,
        "traffic": job.traffic if method.predicts else None,
        "horizon": horizon if method.predicts else None,
        "ablation": key.horizon is not None,
        "spec": job.source.name,
        "mission": None if mission is None else mission.name,
        "spec_hash": job.source.digest,
        "schedule": key.schedule,
        "fault_type": kind,
        "duration": duration,
        "density": key.density,
        "vehicles": None if mission is None else mission.traffic.vehicles,
        "seed": key.seed,
        "oracle_horizon": horizon,
    }


def run_rollout(job: RolloutJob) -> dict[str, Any]:
    """The record of one rollout (never raises; a failure is the record's ``error``)."""
    start, cpu = time.perf_counter(), time.process_time()
    key = job.key
    method = lookup_method(key.method)
    mission: Mission | None = None
    try:
        mission = with_density(job.source.mission(), key.density)
        record = _describe(job, method, mission)
        record.update(_run(job, method, mission, start))
        record[TIMING]["cpu_s"] = time.process_time() - cpu
        return record
    except Exception as error:  # recorded; the campaign goes on
        record = _describe(job, method, mission)
        detail = " ".join(f"{type(error).__name__}: {error}".split())
        where = traceback.extract_tb(error.__traceback__)[-1]
        record["error"] = f"{detail} (at {where.filename}:{where.lineno})"
        record[TIMING] = {"wall_s": time.perf_counter() - start}
        return record


def _run(job: RolloutJob, method: Method, mission: Mission, start: float) -> dict[str, Any]:
    key = job.key
    settings = RunSettings(
        schedule=key.schedule, seed=key.seed, monitor=method.monitor, horizon=key.horizon,
        planner=key.planner, activation_delay=job.onset if key.schedule else None,
        traffic=job.traffic if method.predicts else None, fallback=method.fallback,
        deadline=math.inf,
    )  # fmt: skip
    horizon = key.horizon if key.horizon is not None else mission.monitor.horizon
    oracle = _Oracle(horizon, faulted=key.schedule is not None)
    episode = Episode(mission, settings, on_decision=oracle)
    oracle.episode = episode
    result = episode.run()
    wall = time.perf_counter() - start
    monitor_s, fallback_s, calls, misses = _times(result.records, mission.fallback.deadline)
    found = detection(oracle.steps) if key.schedule is not None else None
    frr = false_rejections(oracle.steps) if key.schedule is None else None
    return {
        "success": result.success,
        "cause": result.cause,
        "steps": result.steps,
        "collision": result.cause == "collision",
        "restricted": _restricted(result),
        "platform_violation": _platform_violation(mission, result),
        "rejections": result.rejections,
        "fallbacks": result.fallbacks,
        "emergencies": result.emergencies,
        "fault_steps": result.fault_steps,
        "fallback_calls": calls,
        "labels": sum(s.label is not None for s in oracle.steps),
        "detection": None if found is None else {
            **dataclasses.asdict(found), "late": found.late},
        "frr": None if frr is None else dataclasses.asdict(frr),
        "error": None,
        TIMING: {
            "wall_s": wall,
            "sim_s": wall - monitor_s - fallback_s - oracle.seconds,
            "monitor_s": monitor_s,
            "fallback_s": fallback_s,
            "oracle_s": oracle.seconds,
            "deadline_misses": misses,
        },
    }
