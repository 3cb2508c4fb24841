"""Nominal (fault-free) success of the rule-based planner on the shipped layouts.

Runs `PLANNERS["rule"]` in `MissionEnv` on each shipped layout for seeds 0–9
and prints: layout, successes/10, failure causes, median episode wall time.
The target is a nominal success rate ≥ 0.9 per layout.

    .venv/bin/python bench/planner_nominal.py [--seeds 10] [--planner rule] [--verbose]

What-if flags (the shipped files stay as they are): ``--time-budget S``,
``--fuel-budget L`` and ``--deadline-slack S`` (added to every checkpoint
deadline) rerun the table with a changed budget, to tell a planner limit from
a mission that traffic makes too tight.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections import Counter
from pathlib import Path

from rtaa.sim import MissionEnv
from rtaa.sim.planner import PLANNERS
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission

LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
SPECS = Path(__file__).resolve().parent.parent / "specs"


def run_episode(env: MissionEnv, planner_name: str, seed: int) -> tuple[dict, int, float]:
    """One episode: (final info, decisions, wall time in s)."""
    planner = PLANNERS[planner_name](env.mission)
    planner.reset()
    started = time.perf_counter()
    env.reset(seed=seed)
    decisions = 0
    while True:
        _, _, terminated, truncated, info = env.step(planner.plan(env.world_state()))
        decisions += 1
        if terminated or truncated:
            return info, decisions, time.perf_counter() - started


def what_if(mission: Mission, args: argparse.Namespace) -> Mission:
    """`mission` with the budget and deadlines the command line asks for."""
    budget = mission.budget
    if args.time_budget is not None:
        budget = dataclasses.replace(budget, time=args.time_budget)
    if args.fuel_budget is not None:
        budget = dataclasses.replace(budget, fuel=args.fuel_budget)
    checkpoints = tuple(
        dataclasses.replace(c, deadline=c.deadline + args.deadline_slack)
        if c.deadline is not None
        else c
        for c in mission.checkpoints
    )
    return dataclasses.replace(mission, budget=budget, checkpoints=checkpoints)


def describe(info: dict) -> str:
    """The failure cause, with the budget that ran out."""
    if info["cause"] == "budget":
        return "budget (" + ", ".join(v.removeprefix("budget.") for v in info["violations"]) + ")"
    return str(info["cause"])


def main() -> None:
    """Print the nominal-success table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--planner", default="rule", choices=sorted(PLANNERS))
    parser.add_argument("--verbose", action="store_true", help="one line per episode")
    parser.add_argument("--time-budget", type=float, help="what if: time budget, s")
    parser.add_argument("--fuel-budget", type=float, help="what if: fuel budget, L")
    parser.add_argument("--deadline-slack", type=float, default=0.0,
                        help="what if: seconds added to every checkpoint deadline")
    args = parser.parse_args()

    print(f"| layout | successes/{args.seeds} | failure causes | median wall time / episode |")
    print("| --- | --- | --- | --- |")
    for layout in LAYOUTS:
        env = MissionEnv(mission=what_if(load_mission(SPECS / f"{layout}.mission"), args))
        causes: Counter[str] = Counter()
        walls = []
        for seed in range(args.seeds):
            info, decisions, wall = run_episode(env, args.planner, seed)
            causes[describe(info)] += 1
            walls.append(wall)
            if args.verbose:
                print(
                    f"  {layout} seed {seed}: {describe(info)} at t={info['time']:.1f} s, "
                    f"fuel {info['fuel']:.4f} L, visited {info['visited']}, "
                    f"{decisions} decisions, {wall:.2f} s"
                )
        successes = causes.pop("success", 0)
        failures = ", ".join(f"{c} ×{n}" for c, n in causes.most_common()) or "—"
        print(
            f"| {layout} | {successes}/{args.seeds} | {failures} | "
            f"{statistics.median(walls):.2f} s |"
        )


if __name__ == "__main__":
    main()
