"""Time the MPC fallback on rejected decision states: median and p99 at N = 10 and 20.

Usage: python bench/fallback_cost.py [--states 500] [--vehicles 20] [--traffic rss]
                                     [--seeds-from 100] [--no-ipopt]

Decision states are real and rejected: the three shipped layouts run in
highway-env with `--vehicles` other vehicles under each of their six fault
schedules (seeds `--seeds-from`, +1, ...), guarded by the successor-safe monitor
with `--traffic` (default: the monitor's); every input the monitor rejects is kept,
until `--states`.
Each state is then handed to the MPC fallback at N = 10 and N = 20 (δ = 0.2 s,
the shipped specs' step), in the order the episodes met them (warm-started from
the previous solve; reset when a new episode begins), with the default QP solver
(DAQP under sqpmethod) and, on the same states in the same run, with ipopt on
the same problem; the ratio of the medians is printed. `FallbackResult.elapsed`
is the time of the whole `solve` (every lane plan, its rollouts and checks).
An outcome is an emergency when the fallback returns one (its cause) or when
the assurance loop would run the emergency law because the monitor's own
S_p ∩ S_m check rejects the plan and every alternative ("plan rejected"); those
are split by whether any held command (every lane, speeds 0 to the limit in
2.5 m/s steps) passes the monitor there — when none does, the state is already
lost and the emergency law is the only answer — and the share among the others
is printed too.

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
from rtaa.model.command import Command, CommandPlan
from rtaa.model.reachable import DEFAULT_TRAFFIC
from rtaa.model.state import MonitorInput
from rtaa.monitor.base import Decision, register_monitor
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.sim.runner import RunSettings, run_episode
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission

SPECS = Path(__file__).resolve().parent.parent / "specs"
LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")

_REJECTED: list[tuple[Mission, MonitorInput, int]] = []
_EPISODE = [0]


@register_monitor("rtaa-recording")
class _Recording(SuccessorSafeMonitor):
    """The successor-safe monitor, keeping every input it rejects (for this bench)."""

    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        decision = super().decide(inp, u_nom)
        if not decision.accepted:
            _REJECTED.append((self.mission, inp, _EPISODE[0]))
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
                _EPISODE[0] = episodes
        seed += 1
    return _REJECTED[:count], episodes


def _stats(values: list[float]) -> str:
    ms = np.array(values) * 1e3
    median, p99 = np.median(ms), np.percentile(ms, 99)
    return f"median {median:.3f} ms, p99 {p99:.3f} ms, max {ms.max():.2f} ms"


def time_solver(states, horizon: int, solver: str, traffic: str):
    """Solve times of every state in episode order, and the outcome (ok or the
    emergency's cause) that the assurance loop would act on."""
    fallbacks, monitors = {}, {}
    times: list[float] = []
    outcomes: collections.Counter[str] = collections.Counter()
    episode = None
    for mission, inp, number in states:
        key = id(mission)
        if key not in fallbacks:
            fallbacks[key] = make_fallback(
                "mpc", mission, traffic=traffic, horizon=horizon, step=0.2, solver=solver,
                deadline=10.0,
            )  # fmt: skip
            monitors[key] = SuccessorSafeMonitor(mission, traffic=traffic)
        fallback = fallbacks[key]
        if number != episode:
            fallback.reset()
            episode = number
        result = fallback.solve(inp)
        times.append(result.elapsed)
        if result.status == "emergency":
            outcomes[(result.cause or "").split(":")[0].split(" (")[0]] += 1
        elif any(r.plan is not None and monitors[key].check_plan(inp, r.plan).accepted
                 for r in (result, *result.alternatives)):
            outcomes["ok"] += 1
        elif _some_command_passes(monitors[key], mission, inp):
            outcomes["plan rejected"] += 1
        else:
            outcomes["plan rejected, no command passes"] += 1
    return times, outcomes


def _some_command_passes(monitor: SuccessorSafeMonitor, mission: Mission, inp) -> bool:
    """Whether any held command (every lane, target speeds 0, 2.5, ... m/s up to the limit)
    passes the monitor at `inp`: when none does, the state is lost for every command a
    planner could hold, and the emergency law is the loop's only answer."""
    road = mission.road
    speeds = np.arange(0.0, road.speed_limit + 1e-9, 2.5)
    return any(
        monitor.check_plan(inp, CommandPlan.held(Command(lane, float(v)))).accepted
        for lane in range(road.lanes) for v in speeds
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=500)
    parser.add_argument("--vehicles", type=int, default=20)
    parser.add_argument("--traffic", default=DEFAULT_TRAFFIC)
    parser.add_argument("--seeds-from", type=int, default=100)
    parser.add_argument("--no-ipopt", action="store_true")
    args = parser.parse_args()
    start = time.perf_counter()
    states, episodes = rejected_states(args.states, args.vehicles, args.traffic, args.seeds_from)
    print(f"{len(states)} rejected decision states from {episodes} faulted episodes "
          f"({args.vehicles} vehicles, traffic {args.traffic}), sampled in "
          f"{time.perf_counter() - start:.0f} s")
    for horizon in (10, 20):
        times, outcomes = time_solver(states, horizon, "daqp", args.traffic)
        line = f"N={horizon:2d} daqp : {_stats(times)}"
        if not args.no_ipopt:
            slow, _ = time_solver(states, horizon, "ipopt", args.traffic)
            ratio = statistics.median(slow) / statistics.median(times)
            line += f"   | ipopt: {_stats(slow)}  (ipopt / daqp median ×{ratio:.1f})"
        print(line)
        total = sum(outcomes.values())
        emergencies = total - outcomes["ok"]
        causes = ", ".join(f"{k} {v}" for k, v in outcomes.most_common() if k != "ok")
        share = emergencies / total
        print(f"       emergency outcomes {emergencies}/{total} = {share:.3f} ({causes or 'none'})")
        lost = outcomes["plan rejected, no command passes"]
        avoidable = (emergencies - lost) / max(total - lost, 1)
        print(f"       where some held command passes the monitor: {emergencies - lost}/"
              f"{total - lost} = {avoidable:.3f}")


if __name__ == "__main__":
    main()
