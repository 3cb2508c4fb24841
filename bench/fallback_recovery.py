"""Mission recovery by fallback: the paper's conservative law against the MPC, side by side.

Usage: python bench/fallback_recovery.py [--seeds 0 1 2 3 4] [--traffic nominal highway-env]
                                         [--jobs 2] [--specs adjacent_early ...]

Runs every shipped layout × its six fault schedules × the seeds under
``--monitor rtaa``, once with ``--fallback conservative`` and once with
``--fallback mpc``, for each traffic model given (the monitor's and, so, the
fallback's), and prints per (traffic, fallback): mission success with its
Wilson 95 % interval, the failure causes, collisions, fallback calls and
emergency-law runs per episode. Then every episode the conservative fallback
loses by "missed checkpoint" or "restricted entry", with what the MPC did
there. The traffic models are `nominal` and the monitor's default (`DEFAULT_TRAFFIC`).
Target: success with ``mpc`` ≥ 0.85, and no collision.
"""

from __future__ import annotations

import argparse
import collections
import itertools
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from rtaa.model.reachable import DEFAULT_TRAFFIC
from rtaa.sim.runner import RunSettings, run_episode
from rtaa.spec.compile import load_mission

SPECS = Path(__file__).resolve().parent.parent / "specs"
LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")


def episode(job: tuple[str, str, int, str, str]) -> tuple[tuple[str, str, int, str, str], dict]:
    """Run one episode; the job and a summary of its result."""
    spec, schedule, seed, traffic, fallback = job
    mission = load_mission(SPECS / f"{spec}.mission")
    settings = RunSettings(
        schedule=schedule, seed=seed, monitor="rtaa", traffic=traffic, fallback=fallback
    )
    result = run_episode(mission, settings)
    return job, {
        "cause": result.cause or "unfinished",
        "fallbacks": result.fallbacks,
        "emergencies": result.emergencies,
        "steps": result.steps,
    }


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a proportion (95 %)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (centre - half, centre + half)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--traffic", nargs="+", default=["nominal", DEFAULT_TRAFFIC])
    parser.add_argument("--specs", nargs="+", default=list(LAYOUTS))
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    jobs = []
    for spec in args.specs:
        schedules = [s.name for s in load_mission(SPECS / f"{spec}.mission").schedules]
        for schedule, seed, traffic, fallback in itertools.product(
            schedules, args.seeds, args.traffic, ("conservative", "mpc")
        ):
            jobs.append((spec, schedule, seed, traffic, fallback))
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = dict(pool.map(episode, jobs))
    print(f"{len(jobs)} episodes in {time.perf_counter() - start:.0f} s ({args.jobs} workers)")
    for traffic in args.traffic:
        for fallback in ("conservative", "mpc"):
            runs = [r for (_, _, _, t, f), r in results.items() if t == traffic and f == fallback]
            n = len(runs)
            wins = sum(r["cause"] == "success" for r in runs)
            low, high = wilson(wins, n)
            causes = collections.Counter(r["cause"] for r in runs if r["cause"] != "success")
            collisions = causes.get("collision", 0)
            per = sum(r["fallbacks"] for r in runs) / n
            emergency = sum(r["emergencies"] for r in runs) / n
            listed = ", ".join(f"{c} {k}" for c, k in causes.most_common()) or "none"
            print(f"traffic {traffic:11s} fallback {fallback:12s}: success {wins}/{n} = "
                  f"{wins / n:.2f} [{low:.2f}, {high:.2f}]; collisions {collisions}; "
                  f"fallbacks/episode {per:.1f}, emergencies/episode {emergency:.1f}; "
                  f"failures: {listed}")
    print("\nepisodes conservative loses by missed checkpoint or restricted entry:")
    for (spec, schedule, seed, traffic, fallback), r in sorted(results.items()):
        lost = r["cause"] in ("missed checkpoint", "restricted entry")
        if fallback != "conservative" or not lost:
            continue
        mpc = results[(spec, schedule, seed, traffic, "mpc")]
        print(f"  {spec} {schedule} seed {seed} traffic {traffic}: conservative {r['cause']} "
              f"→ mpc {mpc['cause']} (fallbacks {mpc['fallbacks']}, "
              f"emergencies {mpc['emergencies']})")


if __name__ == "__main__":
    main()
