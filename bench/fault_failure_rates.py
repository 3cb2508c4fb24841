"""Mission failure rate of each fault type × severity WITHOUT any monitor.

For every fault type, the shipped schedules ``<type>_persistent`` and
``<type>_partial`` of each layout are run with their fault's severity set to
mild, moderate and severe in turn (activation and duration as shipped), over
seeds 0..N−1, by the faulty planner alone (monitor ``none``). The first row is
the fault-free planner on the same worlds, the floor every other row sits on.
Prints one Markdown table: failures / episodes per duration variant, overall,
and the failure causes.

    .venv/bin/python bench/fault_failure_rates.py [--seeds 3] [--workers 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from rtaa.sim.runner import RunSettings, run_episode
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import FaultKind, FaultSchedule, Severity

LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
DURATIONS = ("persistent", "partial")
SPECS = Path(__file__).resolve().parent.parent / "specs"

Job = tuple[str, str | None, str | None, str, int]
"""(layout, fault type or None, severity or None, duration variant, seed)."""


def _run(job: Job) -> tuple[Job, str]:
    """Run one episode; its cause ("success", "budget", ...; "unfinished" at the step limit)."""
    layout, kind, severity, duration, seed = job
    mission = load_mission(SPECS / f"{layout}.mission")
    schedule: FaultSchedule | None = None
    if kind is not None and severity is not None:
        shipped = mission.schedule(f"{kind}_{duration}")
        faults = tuple(dataclasses.replace(f, severity=Severity(severity)) for f in shipped.faults)
        schedule = FaultSchedule(shipped.name, faults)
    # No assurance: the fallback never runs (it is only built).
    settings = RunSettings(schedule=schedule, seed=seed, fallback="conservative")
    result = run_episode(mission, settings)
    return job, result.cause or "unfinished"


def _jobs(seeds: int) -> list[Job]:
    jobs: list[Job] = [(layout, None, None, "none", s) for layout in LAYOUTS for s in range(seeds)]
    for kind, severity in itertools.product(FaultKind, Severity):
        for duration, layout, s in itertools.product(DURATIONS, LAYOUTS, range(seeds)):
            jobs.append((layout, kind.value, severity.value, duration, s))
    return jobs


def main() -> None:
    """Print the failure-rate table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 (default 3)")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args()

    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        outcomes = list(pool.map(_run, _jobs(args.seeds), chunksize=4))
    causes: dict[tuple[str, str, str], Counter[str]] = {}
    for (_, kind, severity, duration, _), cause in outcomes:
        key = (kind or "no fault", severity or "-", duration)
        causes.setdefault(key, Counter())[cause] += 1

    episodes = len(LAYOUTS) * args.seeds
    print(f"{len(LAYOUTS)} layouts × {args.seeds} seeds = {episodes} episodes a cell; no monitor")
    print()
    print("| fault | severity | persistent | partial | overall | failure causes |")
    print("| --- | --- | --- | --- | --- | --- |")
    rows = [("no fault", "-")] + [(k.value, s.value) for k in FaultKind for s in Severity]
    for kind, severity in rows:
        variants = ("none",) if kind == "no fault" else DURATIONS
        counters = [causes[(kind, severity, d)] for d in variants]
        failed = [sum(n for c, n in counter.items() if c != "success") for counter in counters]
        total = Counter[str]()
        for counter in counters:
            total.update(counter)
        cells = [f"{f}/{episodes}" for f in failed]
        if len(cells) == 1:
            cells = [cells[0], "-"]
        overall = sum(failed) / (episodes * len(variants))
        listed = ", ".join(f"{c} {n}" for c, n in total.most_common() if c != "success") or "-"
        print(f"| {kind} | {severity} | {cells[0]} | {cells[1]} | {overall:.2f} | {listed} |")


if __name__ == "__main__":
    main()
