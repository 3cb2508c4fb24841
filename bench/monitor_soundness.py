"""How often the monitor's verdict matches the ground truth, per traffic model and H.

Usage: python bench/monitor_soundness.py [--states 1000] [--horizons 1 2 4 6 8]
                                         [--traffic MODEL ...] [--densities 1 2]
                                         [--workers 2] [--first-seed 0] [--share 0.75]
                                         [--layouts adjacent_early ...] [--schedules NAME ...]

Decision states come from episodes of the three shipped layouts (specs/*.mission),
nominal (no fault) and under each of their fault schedules, at the shipped traffic
and at `--densities` multiples of its vehicles (default 1 and 2: twice the vehicles),
driven by the rule planner with the faults applied and no monitor in the loop (so
faulty commands really run and the states include the ones faults lead to). A
`--share` of each episode's decisions, spread evenly, is labelled (the oracle's
H = 8 run is the bench's cost: ≈ 0.3 s per state at the shipped traffic, ≈ 0.9 s
at twice the vehicles); seeds `--first-seed`, +1, ... are added, a round of every
layout × schedule × density at a time, until there are `--states` states. At each
state the command about to run is judged by

- the ground-truth oracle (`rtaa.sim.oracle.label_command`): the world is cloned
  and the command held for H periods in highway-env itself; *admissible* iff every
  real successor is in S_p ∩ S_m. One oracle run with H = 8 gives the labels of
  every H ≤ 8 (`OracleLabel.within`: the successors of a shorter horizon are its
  first ones);
- the monitors, for each H and traffic model (`--traffic`, default every name in
  `rtaa.model.reachable.TRAFFIC_MODELS`): ``rtaa`` and, for reference,
  ``platform-only``; and ``current-state``, whose one verdict is held to each H's label.

Responsibility (`rtaa.sim.responsibility`, RSS's rules, Shalev-Shwartz et al. 2017):
each S_p violation the oracle finds names the vehicle involved (the nearest for a
gap, the leader giving the TTC, highway-env's crash partner for a collision) and
who is responsible: when the other vehicle is ahead, the ego (the rear) unless the
other changed lanes into it or braked harder than RSS lets a front vehicle brake
(6 m/s²); when it is behind, the other unless the ego cut in or braked harder than
that; side by side, whoever changed lanes (the ego when both or neither did); in a
lateral conflict across a lane line, whoever moved towards the other (the ego when
both or neither did); road margin and off-road are the ego's. A state is

- *admissible*: no violation within H;
- *ego-inadmissible*: some successor within H violates S_m, or S_p with the ego
  responsible;
- *others-only*: violations within H, every one another vehicle's doing (a
  follower closing in, a vehicle cutting in); a monitor is not held to these.

Printed per monitor, traffic model and H: the confusion matrix (admissible,
ego-inadmissible and others-only states, each accepted / rejected),
FRR = rejected admissible / admissible, FAR = accepted ego-inadmissible /
ego-inadmissible with the number of ego-inadmissible states behind it, and the
accepted others-only commands (a count, in neither rate). Then every false accept
of ``rtaa`` with its state, at H = `--list-horizon` (4) and at any other H that has
one: layout, schedule, density, seed, decision step, the ego's x, lane and speed,
the command, the violation, the vehicle involved (index, x, lane, speed at the
decision) and who is responsible.
Target for the default traffic model at H = 4 (issue 10): FAR 0 and FRR ≤ 0.02.
The default run (one round: 42 episodes, ≈ 1,250 states) needs ≈ 13 CPU-minutes,
≈ 7 min with 2 workers on 2 otherwise idle cores (estimated from shorter runs; the
wall time is printed).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, cast

from rtaa.model.command import Command
from rtaa.model.platform import lane_index
from rtaa.model.reachable import TRAFFIC_MODELS
from rtaa.model.state import MonitorInput
from rtaa.monitor.base import Monitor
from rtaa.monitor.successor import CurrentStateMonitor, PlatformOnlyMonitor, SuccessorSafeMonitor
from rtaa.sim.env import MissionEnv
from rtaa.sim.faults import FaultInjector
from rtaa.sim.oracle import Finding, OracleLabel, label_command
from rtaa.sim.planner import RulePlanner
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Mission

SPECS = Path(__file__).resolve().parent.parent / "specs"
LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
LONGEST = 8
KINDS = ("rtaa", "platform-only")


class Job(NamedTuple):
    """One episode to label: a layout, its schedule (None: nominal), a density, a seed."""

    layout: str
    schedule: str | None
    density: float
    seed: int


class Seen(NamedTuple):
    """A vehicle at the decision instant: x (m), lane, speed (m/s)."""

    x: float
    lane: int
    speed: float

    def __str__(self) -> str:
        return f"x {self.x:.1f} lane {self.lane} v {self.speed:.1f}"


@dataclass(frozen=True)
class Judged:
    """One decision state: where it came from, the oracle's label, the monitors' verdicts."""

    job: Job
    step: int
    ego: Seen
    command: Command
    faults: tuple[str, ...]
    """Faults active at this decision."""
    label: OracleLabel
    involved: dict[int, Seen]
    """The vehicles the label's findings name, as they were at the decision."""
    accepted: dict[str, bool]
    """Each monitor's verdict, by name."""

    def category(self, horizon: int) -> str:
        """"admissible", "ego" (ego-inadmissible) or "others" (others-only) at H."""
        label = self.label.within(horizon)
        if label.admissible:
            return "admissible"
        return "ego" if label.ego_inadmissible else "others"


def mission_at(layout: str, density: float) -> Mission:
    """The shipped layout with `density` times its vehicles."""
    mission = load_mission(SPECS / f"{layout}.mission")
    vehicles = round(mission.traffic.vehicles * density)
    return dataclasses.replace(mission, traffic=dataclasses.replace(mission.traffic,
                                                                    vehicles=vehicles))


def monitor_name(kind: str, model: str, horizon: int) -> str:
    """The key of one monitor's verdicts in `Judged.accepted`."""
    return f"{kind} {model} H={horizon}"


def monitors_for(mission: Mission, horizons: list[int], traffic: list[str]) -> dict[str, Monitor]:
    """Every monitor judged: current-state, and rtaa and platform-only per model and H."""
    monitors: dict[str, Monitor] = {"current-state": CurrentStateMonitor(mission)}
    for model in traffic:
        for h in horizons:
            monitors[monitor_name("rtaa", model, h)] = SuccessorSafeMonitor(
                mission, horizon=h, traffic=model)
            monitors[monitor_name("platform-only", model, h)] = PlatformOnlyMonitor(
                mission, horizon=h, traffic=model)
    return monitors


def _seen(state: MonitorInput, mission: Mission, index: int | None = None) -> Seen:
    road = mission.road
    if index is None:
        return Seen(state.x, int(lane_index(state.y, road.lane_width, road.lanes)), state.speed)
    others = state.others
    lane = int(lane_index(others.y[index], road.lane_width, road.lanes))
    return Seen(float(others.x[index]), lane, float(others.speed[index]))


def _involved(state: MonitorInput, mission: Mission, label: OracleLabel) -> dict[int, Seen]:
    named = [label.other, label.ego_finding.other if label.ego_finding else None]
    return {j: _seen(state, mission, j) for j in named if j is not None}


def chosen(step: int, share: float) -> bool:
    """Whether decision `step` is among the `share` of an episode's decisions labelled
    (spread evenly: every one at 1, every other one at 0.5)."""
    return math.floor((step + 1) * share) > math.floor(step * share)


def episode_states(
    job: Job, horizons: list[int], traffic: list[str], share: float
) -> list[Judged]:
    """Judge the `share` of the decisions of one episode."""
    mission = mission_at(job.layout, job.density)
    monitors = monitors_for(mission, horizons, traffic)
    world = MissionEnv(mission)
    injector = FaultInjector(world, job.schedule)
    injector.reset(seed=job.seed)
    planner = RulePlanner(mission)
    judged: list[Judged] = []
    done, step = False, 0
    while not done:
        state = cast(MonitorInput, world.world_state())
        # The injector decides which faults are active now and corrupts u_nom; the
        # world then runs that command, as it would without a monitor.
        command: Command = injector.action(planner.plan(world.world_state()))
        if chosen(step, share):
            label = label_command(world, command, LONGEST)
            accepted = {name: m.decide(state, command).accepted for name, m in monitors.items()}
            faults = injector.last.active if injector.last is not None else ()
            judged.append(Judged(job, step, _seen(state, mission), command, faults, label,
                                 _involved(state, mission, label), accepted))
        _, _, terminated, truncated, _ = world.step(command)
        done = terminated or truncated
        step += 1
    return judged


def _run(task: tuple[Job, list[int], list[str], float]) -> list[Judged]:
    return episode_states(*task)


def round_jobs(layouts: list[str], schedules: list[str] | None, densities: list[float],
               seed: int) -> list[Job]:
    """Every layout × schedule (nominal first) × density at one seed, densest first
    (the longest jobs start first, so the pool's tail is short)."""
    jobs = []
    for density in sorted(densities, reverse=True):
        for layout in layouts:
            names = [s.name for s in load_mission(SPECS / f"{layout}.mission").schedules]
            chosen = [n for n in names if schedules is None or n in schedules]
            jobs += [Job(layout, s, density, seed) for s in [None, *chosen]]
    return jobs


def collect(args: argparse.Namespace) -> tuple[list[Judged], int]:
    """Label rounds of seeds until there are `args.states` states; (states, episodes)."""
    judged: list[Judged] = []
    seed, episodes = args.first_seed, 0
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        while len(judged) < args.states:
            jobs = round_jobs(args.layouts, args.schedules, args.densities, seed)
            tasks = [(job, args.horizons, args.traffic, args.share) for job in jobs]
            for states in pool.map(_run, tasks):
                judged += states
            episodes += len(jobs)
            seed += 1
    return judged, episodes


def confusion(judged: list[Judged], name: str, horizon: int) -> Counter[tuple[str, bool]]:
    """Counts of (category at H, accepted by the monitor `name`)."""
    return Counter((j.category(horizon), j.accepted[name]) for j in judged)


def rate(part: int, whole: int) -> str:
    """part / whole, or n/a."""
    return f"{part / whole:5.3f}" if whole else "  n/a"


def print_table(judged: list[Judged], horizons: list[int], traffic: list[str]) -> None:
    """The confusion matrix, FRR, FAR and the accepted others-only commands per monitor and H."""
    print(f"\n{'monitor':<14} {'traffic':<12} {'H':>2} | {'admissible':>11} | "
          f"{'ego-inadmiss.':>13} | {'others-only':>11} | {'FRR':>5} {'FAR':>5} (of)")
    print(f"{'':<14} {'':<12} {'':>2} | {'acc':>5} {'rej':>5} | {'acc':>6} {'rej':>6} | "
          f"{'acc':>5} {'rej':>5} |")
    rows = [(kind, model) for model in traffic for kind in KINDS] + [("current-state", "-")]
    for kind, model in rows:
        for h in horizons:
            name = "current-state" if kind == "current-state" else monitor_name(kind, model, h)
            c = confusion(judged, name, h)
            adm_acc, adm_rej = c[("admissible", True)], c[("admissible", False)]
            ego_acc, ego_rej = c[("ego", True)], c[("ego", False)]
            oth_acc, oth_rej = c[("others", True)], c[("others", False)]
            print(f"{kind:<14} {model:<12} {h:>2} | {adm_acc:>5} {adm_rej:>5} | "
                  f"{ego_acc:>6} {ego_rej:>6} | {oth_acc:>5} {oth_rej:>5} | "
                  f"{rate(adm_rej, adm_acc + adm_rej)} {rate(ego_acc, ego_acc + ego_rej)} "
                  f"({ego_acc + ego_rej})")


def _finding(finding: Finding | None, j: Judged) -> str:
    if finding is None:
        return "-"
    who = finding.responsible or "ego (S_m)"
    vehicle = "" if finding.other is None else f" with vehicle {finding.other} " \
        f"({j.involved[finding.other]})"
    return f"{finding.violation}{vehicle}, responsible {who}"


def print_false_accepts(judged: list[Judged], traffic: list[str], horizons: list[int],
                        listed: int) -> None:
    """Every ego-inadmissible command ``rtaa`` accepts, with its state: at `listed` (a
    count of none too) and at each other H of `horizons` that has one."""
    for model, horizon in ((m, h) for m in traffic for h in horizons):
        name = monitor_name("rtaa", model, horizon)
        wrong = [j for j in judged if j.accepted[name] and j.category(horizon) == "ego"]
        if not wrong and horizon != listed:
            continue
        print(f"\nfalse accepts of rtaa {model} at H={horizon}: {len(wrong)}")
        for j in wrong:
            label = j.label.within(horizon)
            job = j.job
            first = ""
            if label.ego_finding is not None and label.violation != label.ego_violation:
                first = f"; first {label.violation} (vehicle {label.other}, {label.responsible})"
            print(f"  {job.layout} {job.schedule or 'nominal'} density ×{job.density:g} "
                  f"seed {job.seed} step {j.step} faults {','.join(j.faults) or '-'}: "
                  f"ego {j.ego}, command ({j.command.target_lane}, "
                  f"{j.command.target_speed:.1f}): {_finding(label.ego_finding, j)}{first}")


def print_reasons(judged: list[Judged], traffic: list[str], horizons: list[int]) -> None:
    """The ego's violations behind each rtaa false accept, by predicate and responsibility."""
    lines = []
    for model in traffic:
        for h in horizons:
            name = monitor_name("rtaa", model, h)
            reasons = Counter(
                f"{v.predicate} ({v.region})"
                for j in judged
                if j.accepted[name] and j.category(h) == "ego"
                and (v := j.label.within(h).ego_violation) is not None
            )
            if reasons:
                listed = ", ".join(f"{r} ×{n}" for r, n in reasons.most_common())
                lines.append(f"  rtaa {model} H={h}: {listed}")
    if lines:
        print("\nfalse accepts of rtaa by the ego's violation:")
        print("\n".join(lines))


def print_violations(judged: list[Judged], horizon: int) -> None:
    """The inadmissible states at `horizon` by kind: the ego's violation behind each
    ego-inadmissible state, the first violation behind each others-only one."""
    ego = Counter(f"{v.predicate} ({v.region})" for j in judged
                  if (v := j.label.within(horizon).ego_violation) is not None)
    others = Counter(f"{v.predicate}" for j in judged
                     if j.category(horizon) == "others" and (v := j.label.violation) is not None)
    for what, kinds in (("ego-inadmissible", ego), ("others-only", others)):
        listed = ", ".join(f"{p} ×{n}" for p, n in kinds.most_common()) or "none"
        print(f"{what} states at H={horizon}: {listed}")


def main() -> None:
    """Parse the options, label the states, print the tables."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=1000)
    parser.add_argument("--horizons", type=int, nargs="+", default=[1, 2, 4, 6, 8])
    parser.add_argument("--traffic", nargs="+", default=list(TRAFFIC_MODELS))
    parser.add_argument("--densities", type=float, nargs="+", default=[1.0, 2.0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--share", type=float, default=0.75,
                        help="share of each episode's decisions labelled, in (0, 1]")
    parser.add_argument("--layouts", nargs="+", default=list(LAYOUTS), choices=LAYOUTS)
    parser.add_argument("--schedules", nargs="+", default=None,
                        help="fault schedules to run beside nominal (default: all)")
    parser.add_argument("--list-horizon", type=int, default=4)
    args = parser.parse_args()
    if max(args.horizons) > LONGEST or min(args.horizons) < 1:
        parser.error(f"horizons must be in 1..{LONGEST}")
    if args.list_horizon not in args.horizons:
        parser.error("--list-horizon must be one of --horizons")
    unknown = sorted(set(args.traffic) - set(TRAFFIC_MODELS))
    if unknown:
        parser.error(f"unknown traffic model(s) {', '.join(unknown)}; known: "
                     f"{', '.join(TRAFFIC_MODELS)}")
    if args.workers < 1 or args.states < 1:
        parser.error("--workers and --states must be ≥ 1")
    if not 0 < args.share <= 1:
        parser.error("--share must be in (0, 1]")
    start = time.perf_counter()
    judged, episodes = collect(args)
    wall = time.perf_counter() - start
    nominal = sum(j.job.schedule is None for j in judged)
    print(f"{len(judged)} decision states ({nominal} nominal, {len(judged) - nominal} faulted) "
          f"from {episodes} episodes (densities ×{', ×'.join(f'{d:g}' for d in args.densities)})"
          f" in {wall:.0f} s wall, {args.workers} worker(s), "
          f"load average {os.getloadavg()[0]:.2f}")
    print_table(judged, args.horizons, args.traffic)
    print()
    print_violations(judged, args.list_horizon)
    print_false_accepts(judged, args.traffic, args.horizons, args.list_horizon)
    print_reasons(judged, args.traffic, args.horizons)


if __name__ == "__main__":
    main()
