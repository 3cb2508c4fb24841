"""How often the monitor's verdict matches the ground truth: confusion matrices per H.

Usage: python bench/monitor_soundness.py [--states 540] [--seeds 1] [--horizons 1 2 4 6 8]
                                         [--traffic highway-env nominal]

Decision states come from episodes of the three benchmark layouts, nominal
(no fault) and under each of their fault schedules, driven by the rule planner
with the faults applied and no monitor in the loop (so faulty commands really
run and the states include the ones faults lead to). At every decision the
command about to run is judged by

- the ground-truth oracle (`rtaa.sim.oracle.label_command`): the world is
  cloned and the command held for H periods in highway-env itself; admissible
  iff every real successor is in S_p ∩ S_m. One oracle run with H = 8 gives the
  labels of every H ≤ 8 (the successors of a shorter horizon are its first ones);
- the monitors, for each H and traffic model: ``"rtaa"`` and, for reference,
  ``"platform-only"`` and ``"current-state"``.

Printed per monitor and H: the confusion matrix (rows: oracle admissible /
inadmissible; columns: accepted / rejected), the false-rejection rate FRR =
rejected admissible / admissible and the false-acceptance rate FAR = accepted
inadmissible / inadmissible — a sound monitor has FAR = 0 — and the oracle's
reasons behind the false accepts.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import cast

from rtaa.model.command import Command
from rtaa.model.state import MonitorInput
from rtaa.monitor.base import Decision, Monitor
from rtaa.monitor.successor import CurrentStateMonitor, PlatformOnlyMonitor, SuccessorSafeMonitor
from rtaa.sim.env import MissionEnv
from rtaa.sim.faults import FaultInjector
from rtaa.sim.oracle import OracleLabel, label_command
from rtaa.sim.planner import RulePlanner
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission

SPECS = Path(__file__).resolve().parent.parent / "specs"
LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
LONGEST = 8


@dataclass(frozen=True)
class Judged:
    """One decision state: where it came from, the oracle's label, the monitors' verdicts."""

    source: str
    label: OracleLabel
    decisions: dict[str, Decision]

    def admissible(self, horizon: int) -> bool:
        """The oracle's label for horizon H, from its H = 8 run."""
        v = self.label.violation
        return v is None or v.step > horizon


def monitors_for(mission: Mission, horizons: list[int], traffic: list[str]) -> dict[str, Monitor]:
    monitors: dict[str, Monitor] = {"current-state": CurrentStateMonitor(mission)}
    for h in horizons:
        for model in traffic:
            monitors[f"rtaa {model} H={h}"] = SuccessorSafeMonitor(mission, horizon=h,
                                                                  traffic=model)
            monitors[f"platform-only {model} H={h}"] = PlatformOnlyMonitor(
                mission, horizon=h, traffic=model)
    return monitors


def episode_states(mission: Mission, schedule: str | None, seed: int,
                   monitors: dict[str, Monitor], budget: int) -> list[Judged]:
    """Judge every decision of one episode (at most `budget` of them)."""
    world = MissionEnv(mission)
    injector = FaultInjector(world, schedule)
    injector.reset(seed=seed)
    planner = RulePlanner(mission)
    for monitor in monitors.values():
        monitor.reset()
    judged: list[Judged] = []
    done = False
    while not done and len(judged) < budget:
        state = cast(MonitorInput, world.world_state())
        # The injector decides which faults are active now and corrupts u_nom; the
        # world then runs that command, as it would without a monitor.
        command: Command = injector.action(planner.plan(world.world_state()))
        label = label_command(world, command, LONGEST)
        decisions = {name: m.decide(state, command) for name, m in monitors.items()}
        judged.append(Judged(schedule or "nominal", label, decisions))
        _, _, terminated, truncated, _ = world.step(command)
        done = terminated or truncated
    return judged


def confusion(judged: list[Judged], name: str, horizon: int) -> tuple[int, int, int, int]:
    """(accepted admissible, rejected admissible, accepted inadmissible, rejected inadmissible)."""
    counts = Counter((j.admissible(horizon), j.decisions[name].accepted) for j in judged)
    return (counts[(True, True)], counts[(True, False)],
            counts[(False, True)], counts[(False, False)])


def rate(part: int, whole: int) -> str:
    return f"{part / whole:5.2f}" if whole else "  n/a"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=540)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--horizons", type=int, nargs="+", default=[1, 2, 4, 6, 8])
    parser.add_argument("--traffic", nargs="+", default=["highway-env", "nominal"])
    args = parser.parse_args()
    if max(args.horizons) > LONGEST:
        parser.error(f"horizons must be ≤ {LONGEST}")
    start = time.perf_counter()
    judged: list[Judged] = []
    runs = [(layout, schedule, seed) for seed in range(args.seeds) for layout in LAYOUTS
            for schedule in [None, *(s.name for s in load_mission(SPECS / f"{layout}.mission")
                                     .schedules)]]
    per_run = -(-args.states // len(runs))
    for layout, schedule, seed in runs:
        mission = load_mission(SPECS / f"{layout}.mission")
        monitors = monitors_for(mission, args.horizons, args.traffic)
        judged += episode_states(mission, schedule, seed, monitors, per_run)
    nominal = sum(j.source == "nominal" for j in judged)
    print(f"{len(judged)} decision states ({nominal} nominal, {len(judged) - nominal} faulted) "
          f"from {len(runs)} episodes in {time.perf_counter() - start:.0f} s, "
          f"load average {os.getloadavg()[0]:.2f}")
    # current-state does not look ahead: its one verdict is held to each H's label.
    names = ["current-state"] + [f"{kind} {model} H={{h}}" for model in args.traffic
                                 for kind in ("rtaa", "platform-only")]
    print(f"\n{'monitor':<28} {'H':>2} {'adm':>4} | {'acc|adm':>7} {'rej|adm':>7} | "
          f"{'acc|inad':>8} {'rej|inad':>8} | {'FRR':>5} {'FAR':>5}")
    false_accepts: dict[str, Counter[str]] = {}
    for template in names:
        for h in args.horizons:
            name = template.format(h=h)
            tp, fr, fa, tn = confusion(judged, name, h)
            print(f"{name.replace(f' H={h}', ''):<28} {h:>2} {tp + fr:>4} | {tp:>7} {fr:>7} | "
                  f"{fa:>8} {tn:>8} | {rate(fr, tp + fr)} {rate(fa, fa + tn)}")
            reasons = Counter(
                f"{j.label.violation.predicate} ({j.label.violation.region})"
                for j in judged
                if j.decisions[name].accepted and not j.admissible(h) and j.label.violation
            )
            if reasons and name.startswith("rtaa"):
                false_accepts[name] = reasons
    if false_accepts:
        print("\nfalse accepts of rtaa, by the oracle's first violation:")
        for name, reasons in false_accepts.items():
            print(f"  {name}: " + ", ".join(f"{r} ×{n}" for r, n in reasons.most_common(5)))


if __name__ == "__main__":
    main()
