"""Wall time of the simulated episode: per decision step, per 40-step episode, per oracle label.

For each shipped layout, at its shipped traffic (vehicle count and density) and
with twice the vehicles, runs 40-decision episodes of the fault-free planner
(monitor ``none``) for seeds 0..N−1 and prints the median wall time of one
decision step (planner + fault wrapper + 15 highway-env frames with mission
tracking), of one whole 40-step episode (incl. reset), and of one ground-truth
oracle label at the monitor's horizon (clone + H decisions), sampled at every
10th decision.

    .venv/bin/python bench/episode_cost.py [--seeds 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

from rtaa.sim.oracle import label_command
from rtaa.sim.runner import Episode, RunSettings
from rtaa.sim.trace import StepRecord
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission

LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
SPECS = Path(__file__).resolve().parent.parent / "specs"
STEPS = 40


def _measure(mission: Mission, seed: int) -> tuple[list[float], float, int, list[float]]:
    """(step times, episode time, steps taken, oracle label times) of one episode, s."""
    # No assurance: the fallback never runs (it is only built).
    episode = Episode(mission, RunSettings(seed=seed, steps=STEPS, fallback="conservative"))
    steps: list[float] = []
    labels: list[float] = []
    last = time.perf_counter()

    def on_step(record: StepRecord) -> None:
        nonlocal last
        now = time.perf_counter()
        steps.append(now - last)
        if record.step % 10 == 0 and record.cause is None:
            started = time.perf_counter()
            label_command(episode.world, record.executed)
            labels.append(time.perf_counter() - started)
        last = time.perf_counter()  # the label is not part of the next step

    started = time.perf_counter()
    result = episode.run(on_step)
    total = time.perf_counter() - started - sum(labels)
    return steps, total, result.steps, labels


def main() -> None:
    """Print the cost table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 (default 3)")
    args = parser.parse_args()

    print(f"seeds 0..{args.seeds - 1}, {STEPS}-decision episodes, fault-free planner, no monitor")
    print()
    print(
        "| layout | vehicles | density | median step (ms) | median 40-step episode (s) "
        "| episodes reaching 40 steps | median oracle label, H=4 (ms) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for layout in LAYOUTS:
        shipped = load_mission(SPECS / f"{layout}.mission")
        for factor in (1, 2):
            vehicles = factor * shipped.traffic.vehicles
            traffic = dataclasses.replace(shipped.traffic, vehicles=vehicles)
            mission = dataclasses.replace(shipped, traffic=traffic)
            steps: list[float] = []
            episodes: list[float] = []
            labels: list[float] = []
            full = 0
            for seed in range(args.seeds):
                step_times, total, taken, label_times = _measure(mission, seed)
                steps += step_times
                labels += label_times
                if taken == STEPS:
                    full += 1
                    episodes.append(total)
            episode = f"{statistics.median(episodes):.2f}" if episodes else "-"
            print(
                f"| {layout} | {traffic.vehicles} | {traffic.density:g} "
                f"| {1e3 * statistics.median(steps):.1f} | {episode} | {full}/{args.seeds} "
                f"| {1e3 * statistics.median(labels):.0f} |"
            )


if __name__ == "__main__":
    main()
