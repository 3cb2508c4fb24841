"""What the monitor costs the mission when nothing is wrong: fault-free runs, with and without it.

Usage: python bench/fault_free.py [--seeds 0 1 ... 9] [--monitors none rtaa]
                                  [--traffic default] [--specs adjacent_early ...]
                                  [--workers 2]

Runs every shipped layout (specs/*.mission) at each seed with no fault schedule,
through `rtaa.sim.runner.run_episode` with the mission's own fallback, once per
monitor (`--monitors`, default ``none`` and ``rtaa``) and, for a monitor that
predicts, once per traffic model (`--traffic`: names of
`rtaa.model.reachable.TRAFFIC_MODELS`, or ``default`` for the monitor's default
model). Printed per (monitor, traffic model):

- mission success: successful episodes / episodes, with its Wilson 95 % interval;
- Δ success: its success rate minus that of ``none`` on the same episodes
  (target: within 0.1, i.e. Δ ≥ −0.1);
- rejected share: commands the monitor rejected / commands judged, over every
  decision of every episode (target ≤ 0.02: a monitor that rejects the fault-free
  planner's commands drives the mission with its fallback instead);
- fallbacks (fb/ep) and emergency-law runs (em/ep) per episode, collisions, and
  the failure causes;

then every episode that failed under a monitor but not under ``none``.
These are the targets of issue 10 for the default ``--monitor rtaa``.
"""

from __future__ import annotations

import argparse
import collections
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import NamedTuple

from fallback_recovery import wilson  # the bench's one Wilson interval

from rtaa.model import reachable
from rtaa.model.reachable import TRAFFIC_MODELS
from rtaa.sim.runner import RunSettings, run_episode
from rtaa.spec.compile import load_mission

SPECS = Path(__file__).resolve().parent.parent / "specs"
LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
DEFAULT = "default"
"""The ``--traffic`` value that leaves the model to the monitor."""
UNPREDICTING = ("none", "current-state")
"""Monitors with no traffic model: run once, whatever `--traffic` says."""


class Job(NamedTuple):
    """One fault-free episode."""

    spec: str
    seed: int
    monitor: str
    traffic: str


class Outcome(NamedTuple):
    """What one episode did."""

    cause: str
    steps: int
    rejections: int
    fallbacks: int
    emergencies: int


def default_model() -> str:
    """The name of the traffic model a predicting monitor uses when given none."""
    named = getattr(reachable, "DEFAULT_TRAFFIC", None)
    if isinstance(named, str):
        return named
    chosen = reachable.traffic_bounds(None)
    return next((name for name, model in TRAFFIC_MODELS.items() if model == chosen), "?")


def episode(job: Job) -> tuple[Job, Outcome]:
    """Run one episode; the job and what it did."""
    mission = load_mission(SPECS / f"{job.spec}.mission")
    traffic = None if job.traffic in (DEFAULT, "-") else job.traffic
    settings = RunSettings(schedule=None, seed=job.seed, monitor=job.monitor, traffic=traffic)
    result = run_episode(mission, settings)
    return job, Outcome(result.cause or "unfinished", result.steps, result.rejections,
                        result.fallbacks, result.emergencies)


def jobs_for(args: argparse.Namespace) -> list[Job]:
    """Every spec × seed × monitor × traffic model (one model for a monitor without one)."""
    jobs = []
    for monitor in args.monitors:
        models = ["-"] if monitor in UNPREDICTING else args.traffic
        for model in models:
            jobs += [Job(spec, seed, monitor, model) for spec in args.specs for seed in args.seeds]
    return jobs


def success(outcomes: list[Outcome]) -> float:
    """The share of successful episodes."""
    return sum(o.cause == "success" for o in outcomes) / len(outcomes)


HEADER = (f"{'monitor (traffic)':<30} {'success':>9} {'95 % CI':>14} {'Δ none':>7} "
          f"{'rejected':>15} {'fb/ep':>6} {'em/ep':>6} {'coll':>4}  failures")


def print_row(label: str, outcomes: list[Outcome], baseline: float | None) -> None:
    """One (monitor, traffic) row: success with its interval, Δ to none, the rejected
    share of commands, fallbacks and emergencies per episode, collisions, failures."""
    n = len(outcomes)
    wins = sum(o.cause == "success" for o in outcomes)
    low, high = wilson(wins, n)
    steps = sum(o.steps for o in outcomes)
    rejected = sum(o.rejections for o in outcomes)
    causes = collections.Counter(o.cause for o in outcomes if o.cause != "success")
    delta = "" if baseline is None else f"{wins / n - baseline:+.2f}"
    failures = ", ".join(f"{c} {k}" for c, k in causes.most_common()) or "none"
    share = f"{rejected}/{steps} {rejected / steps:.3f}"
    print(f"{label:<30} {f'{wins}/{n} {wins / n:.2f}':>9} {f'[{low:.2f}, {high:.2f}]':>14} "
          f"{delta:>7} {share:>15} {sum(o.fallbacks for o in outcomes) / n:>6.1f} "
          f"{sum(o.emergencies for o in outcomes) / n:>6.1f} {causes.get('collision', 0):>4}  "
          f"{failures}")


def main() -> None:
    """Parse the options, run the episodes, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--monitors", nargs="+", default=["none", "rtaa"])
    parser.add_argument("--traffic", nargs="+", default=[DEFAULT],
                        choices=[DEFAULT, *TRAFFIC_MODELS])
    parser.add_argument("--specs", nargs="+", default=list(LAYOUTS))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if "none" not in args.monitors:
        args.monitors.insert(0, "none")  # the baseline every Δ is taken against
    jobs = jobs_for(args)
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        results = dict(pool.map(episode, jobs))
    print(f"{len(jobs)} fault-free episodes ({len(args.specs)} layouts × {len(args.seeds)} seeds)"
          f" in {time.perf_counter() - start:.0f} s wall, {args.workers} worker(s)")
    groups: dict[tuple[str, str], dict[tuple[str, int], Outcome]] = collections.defaultdict(dict)
    for job, outcome in results.items():
        groups[(job.monitor, job.traffic)][(job.spec, job.seed)] = outcome
    baseline = groups[("none", "-")]
    base_rate = success(list(baseline.values()))
    print(HEADER)
    for (monitor, model), runs in groups.items():
        name = f"{DEFAULT}: {default_model()}" if model == DEFAULT else model
        label = monitor if model == "-" else f"{monitor} ({name})"
        print_row(label, list(runs.values()), None if monitor == "none" else base_rate)
    print("\nepisodes lost under a monitor that none completes:")
    lost = [(key, where, o) for key, runs in groups.items() if key[0] != "none"
            for where, o in sorted(runs.items())
            if o.cause != "success" and baseline[where].cause == "success"]
    for (monitor, model), (spec, seed), o in lost:
        print(f"  {monitor} ({model}) {spec} seed {seed}: {o.cause} after {o.steps} steps, "
              f"rejections {o.rejections}, fallbacks {o.fallbacks}, emergencies {o.emergencies}")
    if not lost:
        print("  none")


if __name__ == "__main__":
    main()
