"""Time one successor-safe decision: median and p99 per H and traffic, beside the numpy twin.

Usage: python bench/monitor_cost.py [--spec adjacent_early] [--states 200] [--repeat 5]
                                    [--horizons 1 2 4 6 8] [--vehicles 20 50] [--breakdown]
                                    [--episodes N [--floor]]

Decision states are real: the rule planner drives the shipped layout in
highway-env with the given number of other vehicles (seeds 0, 1, ...) and every
decision instant is kept with the planner's command. Each state is then judged
`--repeat` times by the compiled monitor (`"rtaa"`, CasADi kernel built with the
C compiler) and by `rtaa.monitor.numpy_reference` in the same run. Two times
per decision: the decision proper (prediction, S_p, S_m: `Decision.elapsed`)
and the whole `decide` call, which also builds the Decision (the monitor only
judges: the fallback runs in the assurance loop, `rtaa.assurance`).
`--traffic` picks the traffic model (default: the monitor's, "rss", which accepts
most commands and so checks S_p at every frame and S_m along all H successors;
"highway-env" rejects nearly every command early).
`--breakdown` also times the kernel's parts. Target (decision proper): median
≤ 20 µs and p99 ≤ 50 µs at H = 4 with 20 vehicles.

Those are repeated calls on recorded states. In an episode each decision comes
after a period of simulation, with the caches cold; `--episodes N` also runs N
guarded episodes per traffic size (seeds 0..N−1, H = 4) and prints the
`Decision.elapsed` of every decision taken in them, beside the numpy twin's
time on the same decisions (judged afterwards: at milliseconds a decision, cold
caches do not change its figure) and the ratio of the medians; and, for what the
cold caches cost, each of those decisions taken again at once (the episode runs
the first).

`--floor` (with `--episodes`) prints what no decision can go under in the same
episodes: three compiled calls through the decision's own thin call path
(`rtaa.model.direct`), each timed before the decision at the same instants, cold
and again at once: an empty call (the head and the others' table in, their sum
out); the prediction alone (the ego's H·F frames with the command held,
`VehicleModel.frame_rollout`); and the prediction with S_p at every frame against
one vehicle (`AdmissibilityKernel.least_work`: what the most common decision, one
relevant vehicle, computes at least). Their episodes are separate runs, so that
none warms the decisions of the figures above.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time
from pathlib import Path
from typing import cast

import casadi as ca
import numpy as np

from rtaa.model.codegen import compile_library
from rtaa.model.command import Command
from rtaa.model.compiled import shared_model
from rtaa.model.reachable import DEFAULT_TRAFFIC
from rtaa.model.state import MonitorInput
from rtaa.monitor.base import Decision
from rtaa.monitor.numpy_reference import NumpyReferenceMonitor
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.sim.env import MissionEnv
from rtaa.sim.planner import RulePlanner
from rtaa.sim.runner import RunSettings, run_episode
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission, Traffic

SPECS = Path(__file__).resolve().parent.parent / "specs"


def decision_states(mission: Mission, count: int) -> list[tuple[MonitorInput, Command]]:
    """(input, u_nom) at the decision instants of rule-planner episodes, seeds 0, 1, ..."""
    states: list[tuple[MonitorInput, Command]] = []
    seed = 0
    while len(states) < count:
        env = MissionEnv(mission, seed=seed)
        planner = RulePlanner(mission)
        done = False
        while not done and len(states) < count:
            inp = cast(MonitorInput, env.world_state())
            command = planner.plan(env.world_state())
            states.append((inp, command))
            _, _, terminated, truncated, _ = env.step(command)
            done = terminated or truncated
        seed += 1
    return states


def timings_us(decide, states, repeat: int) -> tuple[list[float], list[float]]:
    """(Decision.elapsed, wall time of the call) of each call, µs. The garbage
    collector runs as it would (not disabled, not forced: a forced full collection
    walks the whole heap and leaves the next call cold, which the in-episode
    figures of `--episodes` measure instead)."""
    inner, outer = [], []
    for _ in range(repeat):
        for inp, command in states:
            start = time.perf_counter_ns()
            decision = decide(inp, command)
            outer.append((time.perf_counter_ns() - start) / 1e3)
            inner.append(getattr(decision, "elapsed", 0.0) * 1e6)
    return inner, outer


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q))


def breakdown(monitor: SuccessorSafeMonitor, states, repeat: int) -> None:
    """Median µs of the parts of the compiled decision, on the same states."""
    kernel = monitor.kernel
    parts = {
        "load buffers": lambda inp, c: kernel.load(inp, c.target_lane, c.target_speed),
        "evaluate kernel": lambda inp, c: kernel.evaluate(),  # S_p and, compiled, S_m
        "whole decide": monitor.decide,
    }
    for name, call in parts.items():
        times = timings_us(call, states, repeat)[1]
        print(f"    {name:<16} median {statistics.median(times):7.1f} µs")
    # What is left is Python: the checks around the call and the Decision.


def in_episodes(mission: Mission, episodes: int, traffic: str
                ) -> tuple[list[float], list[float], list[tuple[MonitorInput, Command]]]:
    """Decision.elapsed, µs, of every decision of `episodes` guarded episodes; of the same
    decision taken again at once (its caches warm: what the cold caches cost is the
    difference); and the (input, u_nom) each judged."""
    elapsed, again = [], []
    judged: list[tuple[MonitorInput, Command]] = []
    decide = SuccessorSafeMonitor.decide

    def recorded(monitor: SuccessorSafeMonitor, inp: MonitorInput, u: Command) -> Decision:
        judged.append((inp, u))
        decision = decide(monitor, inp, u)
        again.append(decide(monitor, inp, u).elapsed * 1e6)  # the episode runs the first
        return decision

    SuccessorSafeMonitor.decide = recorded  # type: ignore[method-assign,assignment]
    try:
        for seed in range(episodes):
            # Decision.elapsed times the monitor alone; the paper's fallback drives the
            # rejections.
            settings = RunSettings(seed=seed, monitor="rtaa", horizon=4, traffic=traffic,
                                   fallback="conservative")
            for record in run_episode(mission, settings).records:
                if record.decision is not None:
                    elapsed.append(record.decision.elapsed * 1e6)
    finally:
        SuccessorSafeMonitor.decide = decide  # type: ignore[method-assign]
    return elapsed, again, judged


def floor_probes(mission: Mission, horizon: int) -> dict[str, object]:
    """The floor's compiled calls, bound to buffers through the thin call path
    (``Bound.call(head, table)``, as `AdmissibilityKernel.decide` calls its kernel):
    "empty call", "prediction alone" and "prediction + S_p, 1 vehicle" (see `--floor`)."""
    kernel = SuccessorSafeMonitor(mission, horizon=horizon).kernel
    config, slots = kernel.config, kernel.slots
    head, others = ca.MX.sym("head", 8), ca.MX.sym("others", slots, 5)
    frames = horizon * config.frames_per_step
    held = ca.repmat(head[6:8], 1, frames)
    rollout = shared_model(config).frame_rollout(frames)(head[:5], held)[0]
    functions = {
        "empty call": ca.Function("floor_empty_call", [head, others],
                                  [ca.sum1(head) + ca.sum1(ca.sum2(others))]),
        "prediction alone": ca.Function("floor_prediction", [head, others],
                                        [ca.sum2(rollout[0, :])]),
        "prediction + S_p, 1 vehicle": kernel.least_work(),
    }
    probes: dict[str, object] = {}
    for name, function in functions.items():
        library = compile_library(function)
        if library.entry is None:
            raise SystemExit("--floor needs the thin call path (the interpreter's C headers)")
        buffers = (np.zeros(8), np.zeros((5, slots)))
        probes[name] = library.entry.Bound(buffers, (np.zeros(1),), (0,), 0, 1,
                                           (1e9, 0.0, 0.0, 0.0, 0.0))
    return probes


def floor_in_episodes(mission: Mission, episodes: int, traffic: str, probe: object
                      ) -> tuple[list[float], list[float]]:
    """µs of `probe`'s call before each decision of `episodes` guarded episodes (as
    `in_episodes`), and of the same call again at once."""
    cold, warm = [], []
    decide = SuccessorSafeMonitor.decide
    call = probe.call  # type: ignore[attr-defined]

    def probed(monitor: SuccessorSafeMonitor, inp: MonitorInput, u: Command) -> Decision:
        head = (inp.x, inp.y, inp.heading, inp.speed, inp.fuel, 1.0, u.target_lane,
                u.target_speed)
        start = time.perf_counter_ns()
        call(head, inp.others.table)
        middle = time.perf_counter_ns()
        call(head, inp.others.table)
        end = time.perf_counter_ns()
        cold.append((middle - start) / 1e3)
        warm.append((end - middle) / 1e3)
        return decide(monitor, inp, u)

    SuccessorSafeMonitor.decide = probed  # type: ignore[method-assign,assignment]
    try:
        for seed in range(episodes):
            run_episode(mission, RunSettings(seed=seed, monitor="rtaa", horizon=4,
                                             traffic=traffic, fallback="conservative"))
    finally:
        SuccessorSafeMonitor.decide = decide  # type: ignore[method-assign]
    return cold, warm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", default="adjacent_early")
    parser.add_argument("--states", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--horizons", type=int, nargs="+", default=[1, 2, 4, 6, 8])
    parser.add_argument("--vehicles", type=int, nargs="+", default=[20, 50])
    parser.add_argument("--traffic", default=DEFAULT_TRAFFIC)
    parser.add_argument("--breakdown", action="store_true")
    parser.add_argument("--episodes", type=int, default=0)
    parser.add_argument("--floor", action="store_true")
    args = parser.parse_args()
    base = load_mission(SPECS / f"{args.spec}.mission")
    print(f"spec {args.spec}, traffic model {args.traffic}, {args.states} decision states "
          f"× {args.repeat}, load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("µs per decision: proper = prediction + S_p + S_m; decide = the whole call "
          "(the Decision built too)")
    print(f"{'H':>2} {'veh':>4} | {'rtaa med':>8} {'p99':>6} {'decide med':>10} {'p99':>6} | "
          f"{'numpy med':>9} {'p99':>7} | {'ratio':>5} | {'reject':>6}")
    for vehicles in args.vehicles:
        mission = dataclasses.replace(base, traffic=Traffic(vehicles, base.traffic.density))
        states = decision_states(mission, args.states)
        for horizon in args.horizons:
            compiled = SuccessorSafeMonitor(mission, horizon=horizon, traffic=args.traffic)
            reference = NumpyReferenceMonitor(mission, horizon=horizon, traffic=args.traffic)
            for inp, command in states[:20]:  # warm caches (plans, automaton states)
                compiled.decide(inp, command)
                reference.decide(inp, command)
            proper, whole = timings_us(compiled.decide, states, args.repeat)
            slow = timings_us(reference.decide, states, max(1, args.repeat // 5))[0]
            rejected = sum(not compiled.decide(i, c).accepted for i, c in states) / len(states)
            print(f"{horizon:>2} {vehicles:>4} | {statistics.median(proper):>8.1f} "
                  f"{percentile(proper, 99):>6.1f} {statistics.median(whole):>10.1f} "
                  f"{percentile(whole, 99):>6.1f} | {statistics.median(slow):>9.1f} "
                  f"{percentile(slow, 99):>7.1f} | "
                  f"{statistics.median(slow) / statistics.median(proper):>5.0f} | {rejected:>6.2f}")
            if args.breakdown:
                breakdown(compiled, states, args.repeat)
        if args.episodes:
            taken, again, judged = in_episodes(mission, args.episodes, args.traffic)
            reference = NumpyReferenceMonitor(mission, horizon=4, traffic=args.traffic)
            slow = timings_us(reference.decide, judged, 1)[0]
            print(f" 4 {vehicles:>4} | in {args.episodes} episodes, {len(taken)} decisions: "
                  f"median {statistics.median(taken):.1f} µs, p99 {percentile(taken, 99):.1f} µs"
                  f" | numpy on them: median {statistics.median(slow):.1f} µs, p99 "
                  f"{percentile(slow, 99):.1f} µs | ratio "
                  f"{statistics.median(slow) / statistics.median(taken):.0f}")
            print(f" 4 {vehicles:>4} | the same decisions again at once (caches warm): median "
                  f"{statistics.median(again):.1f} µs, p99 {percentile(again, 99):.1f} µs")
            if args.floor:
                for name, probe in floor_probes(mission, 4).items():
                    cold, warm = floor_in_episodes(mission, args.episodes, args.traffic, probe)
                    print(f" 4 {vehicles:>4} | floor, {name} at the same instants: median "
                          f"{statistics.median(cold):.1f} µs, p99 {percentile(cold, 99):.1f} µs"
                          f" | again at once: median {statistics.median(warm):.1f} µs")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
