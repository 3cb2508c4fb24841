"""Why the ORCA adapter "recovers" mission faults: its interventions, paired with no assurance.

Runs the campaign's faulted grid (seeds × shipped layouts × schedules ×
densities, the fault onset randomized as `rtaa bench` does) twice per
rollout key — the faulty planner alone (``none``) and behind the ORCA adapter
(``orca``) — and classifies every ORCA replacement of a faulty command: it
vetoed the fault's lane change (kept the current lane), it moved to another
lane, or it changed the speed only. It prints success per fault type for both
methods, and for the rollouts ORCA wins over ``none`` (same key), which of its
interventions were there. The two runs share every seed, so the pairing is exact.

    .venv/bin/python bench/orca_faults.py [--seeds 0-2] [--jobs 2]
"""

from __future__ import annotations

import argparse
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from rtaa.bench.grid import Campaign, RolloutKey, SpecSource, with_density
from rtaa.sim.runner import Episode, RunSettings


def _classify(record: object, lane: int) -> str | None:
    """What ORCA did to a fault-active command at a decision (None: accepted it)."""
    faulty, executed = record.faulty, record.executed  # type: ignore[attr-defined]
    if not record.rejected:  # type: ignore[attr-defined]
        return None
    if faulty.target_lane != lane and executed.target_lane == lane:
        return "vetoed the faulty lane change"
    if executed.target_lane != faulty.target_lane:
        return "moved to another lane"
    return "changed the speed only"


def _run(job: tuple[RolloutKey, SpecSource, tuple[float, float]]) -> tuple[str, str, bool,
                                                                            Counter[str]]:
    key, source, onset = job
    mission = with_density(source.mission(), key.density)
    settings = RunSettings(schedule=key.schedule, seed=key.seed, monitor=key.method,
                           activation_delay=onset, fallback="conservative")
    result = Episode(mission, settings).run()
    found: Counter[str] = Counter()
    for r in result.records:
        if r.faults:
            kind = _classify(r, r.ego[4])
            if kind is not None:
                found[kind] += 1
        elif r.rejected:
            found["intervened without a fault"] += 1
    return key.id, key.method, result.success, found


def main() -> None:
    """Print the table and the paired breakdown."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 (default 3)")
    parser.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    args = parser.parse_args()
    campaign = Campaign(seeds=tuple(range(args.seeds)), methods=("none", "orca"), horizons=())
    sources = {s.path: s for s in campaign.sources()}
    keys = campaign.rollouts(list(sources.values()))
    jobs = [(k, sources[k.spec], campaign.onset) for k in keys]
    with ProcessPoolExecutor(args.jobs, mp_context=get_context("spawn")) as pool:
        results = list(pool.map(_run, jobs, chunksize=2))
    by_key = {(k.spec, k.schedule, k.density, k.seed, k.method): r for k, r in zip(keys, results,
                                                                                   strict=True)}
    table: Counter[tuple[str, str, bool]] = Counter()
    for k, (_, method, success, _) in zip(keys, results, strict=True):
        table[(method, str(k.schedule).split("_")[0], success)] += 1
    print(f"{len(keys) // 2} faulted rollouts per method, onset {campaign.onset} s")
    print("| fault type | none success | orca success |")
    print("| --- | --- | --- |")
    for kind in ("checkpoint", "restricted", "infeasibility"):
        cells = []
        for method in ("none", "orca"):
            won = table[(method, kind, True)]
            cells.append(f"{won}/{won + table[(method, kind, False)]}")
        print(f"| {kind} | {cells[0]} | {cells[1]} |")
    wins, losses = Counter[str](), Counter[str]()
    n_wins = n_losses = 0
    interventions: Counter[str] = Counter()
    for (spec, sched, density, seed, method), (_, _, success, found) in by_key.items():
        if method != "orca":
            continue
        interventions.update(found)
        alone = by_key[(spec, sched, density, seed, "none")][2]
        if success and not alone:
            n_wins += 1
            wins.update(set(found))
        elif alone and not success:
            n_losses += 1
            losses.update(set(found))
    print(f"\nORCA's interventions over all its rollouts: {dict(interventions)}")
    print(f"ORCA succeeds where none fails: {n_wins} rollouts; with at least one "
          f"intervention of each kind: {dict(wins)}")
    print(f"ORCA fails where none succeeds: {n_losses} rollouts; {dict(losses)}")


if __name__ == "__main__":
    main()
