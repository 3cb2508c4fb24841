"""The shipped DQN pilot's fault-free mission success (issue 11's acceptance: ≥ 0.6).

Usage: python bench/dqn_fault_free.py [--planner dqn] [--seeds 0 1 ... 9]
                                      [--monitor none] [--specs adjacent_early ...]
                                      [--workers 1]

Runs each shipped layout (specs/*.mission, the spec's own traffic) at each seed
with no fault schedule and the registered planner `--planner` (default the
shipped DQN, ``dqn``; ``rule`` for the rule planner beside it), through
`rtaa.sim.runner.Episode`, optionally guarded by `--monitor`. Prints each
episode's outcome, then mission success per layout and overall with its Wilson
95 % interval, and the failure causes.

Beside a planner other than ``rule``, the rule planner shadows it: at each
decision it plans from the same state (its own lane-change timer advancing only
on its own plans), and the bench prints how often the two agree on the lane and
on the whole command (lane and target speed within 0.5 m/s): a learned pilot
that merely reproduces the rule planner would agree nearly always.
"""

from __future__ import annotations

import argparse
import collections
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import NamedTuple

import numpy as np
from fallback_recovery import wilson  # the bench's one Wilson interval

from rtaa.model.command import Command
from rtaa.sim.planner import PLANNERS, Planner, RulePlanner
from rtaa.sim.runner import Episode, RunSettings
from rtaa.sim.state import WorldState
from rtaa.spec.compile import load_mission

SPECS = Path(__file__).resolve().parent.parent / "specs"
LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")


class Job(NamedTuple):
    """One fault-free episode."""

    spec: str
    seed: int
    planner: str
    monitor: str


class Shadowed:
    """A planner with the rule planner planning beside it from the same states."""

    def __init__(self, planner: Planner, shadow: RulePlanner) -> None:
        self.planner, self.shadow = planner, shadow
        self.decisions = self.same_lane = self.same_command = 0

    def reset(self) -> None:
        """Reset both planners."""
        self.planner.reset()
        self.shadow.reset()

    def plan(self, state: WorldState | np.ndarray) -> Command:
        """The planner's command; the shadow's is only compared with it."""
        command, other = self.planner.plan(state), self.shadow.plan(state)
        self.decisions += 1
        self.same_lane += command.target_lane == other.target_lane
        self.same_command += command.target_lane == other.target_lane and (
            abs(command.target_speed - other.target_speed) <= 0.5
        )
        return command


def episode(job: Job) -> tuple[Job, str, int, tuple[int, int, int]]:
    """Run one episode: the job, its cause ("success", …, or "unfinished"), its steps, and
    (decisions, same lane, same command) against the shadowing rule planner."""
    mission = load_mission(SPECS / f"{job.spec}.mission")
    settings = RunSettings(seed=job.seed, planner=job.planner, monitor=job.monitor)
    planner = Shadowed(PLANNERS[job.planner](mission), RulePlanner(mission))
    result = Episode(mission, settings, planner=planner).run()
    agreement = (planner.decisions, planner.same_lane, planner.same_command)
    return job, result.cause or "unfinished", result.steps, agreement


def main() -> None:
    """Run the grid and print the success figures."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--planner", default="dqn")
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    p.add_argument("--monitor", default="none")
    p.add_argument("--specs", nargs="+", default=list(LAYOUTS))
    p.add_argument("--workers", type=int, default=1)
    args = p.parse_args()
    jobs = [Job(s, seed, args.planner, args.monitor) for s in args.specs for seed in args.seeds]
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            outcomes = list(pool.map(episode, jobs))
    else:
        outcomes = [episode(job) for job in jobs]
    for job, cause, steps, _ in outcomes:
        print(f"{job.spec:15s} seed {job.seed:3d}: {cause} after {steps} steps")
    print(f"\nplanner {args.planner}, monitor {args.monitor}, fault-free, spec traffic")
    for spec in args.specs:
        causes = [c for j, c, _, _ in outcomes if j.spec == spec]
        wins = causes.count("success")
        print(f"  {spec:15s} success {wins}/{len(causes)} = {wins / len(causes):.2f}")
    causes = [c for _, c, _, _ in outcomes]
    wins, n = causes.count("success"), len(causes)
    low, high = wilson(wins, n)
    print(f"  {'all':15s} success {wins}/{n} = {wins / n:.2f}  "
          f"(Wilson 95 % [{low:.2f}, {high:.2f}])")
    failures = collections.Counter(c for c in causes if c != "success")
    if failures:
        print("  failures: " + ", ".join(f"{c} {k}" for c, k in failures.most_common()))
    if args.planner != "rule":
        decisions, lane, command = (sum(o[3][i] for o in outcomes) for i in range(3))
        print(f"  agreement with the rule planner on the same states ({decisions} decisions): "
              f"lane {lane / decisions:.2f}, command {command / decisions:.2f}")


if __name__ == "__main__":
    main()
