"""Nominal (fault-free) success of the rule-based planner on the shipped layouts.

Runs `PLANNERS["rule"]` in `MissionEnv` on each shipped layout for seeds 0–9
and prints: layout, successes/10, failure causes, median episode wall time.
The target is a nominal success rate ≥ 0.9 per layout.

    .venv/bin/python bench/planner_nominal.py [--seeds 10] [--planner rule] [--verbose]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import Counter
from pathlib import Path

from rtaa.sim import MissionEnv
from rtaa.sim.planner import PLANNERS
from rtaa.spec.compile import load_mission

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


def main() -> None:
    """Print the nominal-success table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--planner", default="rule", choices=sorted(PLANNERS))
    parser.add_argument("--verbose", action="store_true", help="one line per episode")
    args = parser.parse_args()

    print(f"| layout | successes/{args.seeds} | failure causes | median wall time / episode |")
    print("| --- | --- | --- | --- |")
    for layout in LAYOUTS:
        env = MissionEnv(mission=load_mission(SPECS / f"{layout}.mission"))
        causes: Counter[str] = Counter()
        walls = []
        for seed in range(args.seeds):
            info, decisions, wall = run_episode(env, args.planner, seed)
            causes[info["cause"]] += 1
            walls.append(wall)
            if args.verbose:
                print(
                    f"  {layout} seed {seed}: {info['cause']} at t={info['time']:.1f} s, "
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
