"""Time the MPC fallback on rejected decision states: median and p99 at N = 10 and 20.

Usage: python bench/fallback_cost.py [--states 500] [--vehicles 20] [--traffic nominal]
                                     [--seeds-from 100] [--repeat 3] [--no-ipopt]

Decision states are real and rejected: the three shipped layouts run in
highway-env with `--vehicles` other vehicles under each of their six fault
schedules (seeds `--seeds-from`, +1, ...), guarded by the successor-safe monitor
with `--traffic`; every input the monitor rejects is kept, until `--states`.
Each state is then handed `--repeat` times to the MPC fallback at N = 10 and
N = 20 (δ = 0.2 s, the shipped specs' step), with the default QP solver (DAQP
under sqpmethod) and, on the same states in the same run, with ipopt on the same
problem; the ratio of the medians is printed. `FallbackResult.elapsed` is the
time of the whole `solve` (every lane plan, its rollouts and checks). The
emergency outcomes are split by cause.

Targets: median ≤ 1.5 ms at N = 10 and ≤ 3.5 ms at N = 20, p99 ≤ 10 ms, emergency
outcomes ≤ 2 %. The fallback's wall-clock deadline is lifted here (10 s), so
the figures measure the solve, not the cut-off.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np

from rtaa.fallback import make_fallback
from rtaa.model.state import MonitorInput
from rtaa.monitor.base import register_monitor
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.sim.runner import RunSettings, run_episode
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission

SPECS = Path(__file__).resolve().parent.parent / "specs"
LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")

_REJECTED: list[tuple[Mission, MonitorInput]] = []


@register_monitor("rtaa-recording")
class _Recording(SuccessorSafeMonitor):
    """The successor-safe monitor, keeping every input it rejects (for this bench)."""

    def decide(self, inp, u_nom):  # type: ignore[no-untyped-def]
        decision = super().decide(inp, u_nom)
        if not decision.accepted:
            _REJECTED.append((self.mission, inp))
        return decision


def rejected_states(count: int, vehicles: int, traffic: str, first_seed: int):
    """(mission, input) pairs the monitor rejected in faulted episodes."""
    missions = []
    for name in LAYOUTS:
        m = load_mission(SPECS / f"{name}.mission")
        dense = dataclasses.replace(m.traffic, vehicles=vehicles)
        missions.append(dataclasses.replace(m, traffic=dense))
    seed, episodes = first_seed, 0
    while len(_REJECTED) < count:
        for mission in missions:
            for schedule in mission.schedules:
                settings = RunSettings(
                    schedule=schedule.name, seed=seed, monitor="rtaa-recording", traffic=traffic,
                    fallback="mpc",
                )  # fmt: skip
                run_episode(mission, settings)
                episodes += 1
        seed += 1
    return _REJECTED[:count], episodes


def _stats(values: list[float]) -> str:
    ms = np.array(values) * 1e3
    median, p99 = np.median(ms), np.percentile(ms, 99)
    return f"median {median:.3f} ms, p99 {p99:.3f} ms, max {ms.max():.2f} ms"


def time_solver(states, horizon: int, solver: str, traffic: str, repeat: int):
    """Per-state best-of-`repeat` solve times, and the statuses/causes of the first solve."""
    fallbacks = {}
    times, outcomes = [], collections.Counter()
    for mission, inp in states:
        key = id(mission)
        if key not in fallbacks:
            fallbacks[key] = make_fallback(
                "mpc", mission, traffic=traffic, horizon=horizon, step=0.2, solver=solver,
                deadline=10.0,
            )  # fmt: skip
        fallback = fallbacks[key]
        best = float("inf")
        for r in range(repeat):
            fallback.reset()
            result = fallback.solve(inp)
            best = min(best, result.elapsed)
            if r == 0:
                cause = result.cause or ""
                kind = cause.split(":")[0].split(" (")[0] if result.status == "emergency" else "ok"
                outcomes[kind] += 1
        times.append(best)
    return times, outcomes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=500)
    parser.add_argument("--vehicles", type=int, default=20)
    parser.add_argument("--traffic", default="nominal")
    parser.add_argument("--seeds-from", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-ipopt", action="store_true")
    args = parser.parse_args()
    start = time.perf_counter()
    states, episodes = rejected_states(args.states, args.vehicles, args.traffic, args.seeds_from)
    print(f"{len(states)} rejected decision states from {episodes} faulted episodes "
          f"({args.vehicles} vehicles, traffic {args.traffic}), sampled in "
          f"{time.perf_counter() - start:.0f} s")
    for horizon in (10, 20):
        times, outcomes = time_solver(states, horizon, "daqp", args.traffic, args.repeat)
        line = f"N={horizon:2d} daqp : {_stats(times)}"
        if not args.no_ipopt:
            slow, _ = time_solver(states, horizon, "ipopt", args.traffic, 1)
            ratio = statistics.median(slow) / statistics.median(times)
            line += f"   | ipopt: {_stats(slow)}  (ipopt / daqp median ×{ratio:.1f})"
        print(line)
        total = sum(outcomes.values())
        emergencies = total - outcomes["ok"]
        causes = ", ".join(f"{k} {v}" for k, v in outcomes.most_common() if k != "ok")
        share = emergencies / total
        print(f"       emergency outcomes {emergencies}/{total} = {share:.3f} ({causes or 'none'})")


if __name__ == "__main__":
    main()
