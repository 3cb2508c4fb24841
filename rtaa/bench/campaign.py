"""Run a campaign's grid into a results directory, resumably.

The directory holds ``campaign.json`` (the campaign's settings, written
first) and ``rollouts.jsonl`` (one record a line, written, flushed and synced
to disk as each rollout ends, in the order they end). Rerun with the same
settings, a campaign reads the records already there as the report does
(`rtaa.bench.records.load_records`), cuts off a torn last line (a writer
killed mid-line), and runs only the rollouts that have no record:
nothing is lost or counted twice. Settings that would change what a record
means (the traffic model, the fault onset, a spec's text) cannot be mixed in
one directory: the rerun refuses and says which differs.

A rollout that raises is recorded with its ``error`` and the campaign goes on;
the report counts these rollouts.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from rtaa.bench.grid import Campaign, CampaignError, RolloutKey, SpecSource
from rtaa.bench.records import ReportError, load_records
from rtaa.bench.rollout import TIMING, RolloutJob, run_rollout

__all__ = [
    "ROLLOUTS", "SETTINGS", "CampaignRun", "resume_records", "run_campaign", "without_timing",
]

ROLLOUTS = "rollouts.jsonl"
SETTINGS = "campaign.json"

Record = dict[str, Any]


def without_timing(record: Record) -> Record:
    """The record without its wall-clock timings: what two runs of a rollout share."""
    return {k: v for k, v in record.items() if k != TIMING}


def resume_records(path: Path) -> list[Record]:
    """The complete records of a ``rollouts.jsonl`` (`rtaa.bench.records.load_records`),
    with a torn last line cut off the file so the next append starts a fresh line."""
    if not path.exists():
        return []
    try:
        records = load_records(path)
    except ReportError as error:
        raise CampaignError(str(error)) from None
    if records.truncated:
        with path.open("r+b") as file:
            file.truncate(records.complete_bytes)
    return list(records)


@dataclass
class CampaignRun:
    """What a campaign run did, and every record of its grid."""

    records: list[Record]
    """The grid's records (resumed ones included), in grid order."""
    ran: int = 0
    """Rollouts run now (the rest were on disk)."""
    errors: int = 0
    """Of all records, those whose rollout raised."""


def _settings(campaign: Campaign, sources: list[SpecSource]) -> dict[str, Any]:
    """``campaign.json``'s settings. Specs are named by their file names (`SpecSource.name`),
    so that a results directory means the same on every machine."""
    grid = {k: list(v) if isinstance(v, tuple) else v
            for k, v in dataclasses.asdict(campaign).items()}
    grid["specs"] = [s.name for s in sources]
    return {
        "traffic": campaign.traffic,
        "onset": list(campaign.onset),
        "specs": {s.name: s.digest for s in sources},
        "grid": grid,
    }


def _check_settings(out: Path, settings: dict[str, Any]) -> None:
    """Refuse a directory whose records mean something else; write the settings."""
    path = out / SETTINGS
    if path.exists():
        old = json.loads(path.read_text(encoding="utf-8"))
        for name in ("traffic", "onset"):
            if old.get(name) != settings[name]:
                raise CampaignError(
                    f"{out} holds a campaign run with {name} {old.get(name)!r}, not "
                    f"{settings[name]!r}: choose another --out, or remove {out}")
        # Directories written before specs were named by file name keyed them by path.
        recorded = {Path(p).name: d for p, d in old["specs"].items()}
        changed = [p for p, d in settings["specs"].items() if recorded.get(p, d) != d]
        if changed:
            raise CampaignError(f"{out} holds records of another version of "
                                f"{', '.join(changed)}: choose another --out, or remove {out}")
        settings = {**settings, "specs": {**recorded, **settings["specs"]}}
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(settings, indent=2) + "\n", encoding="utf-8")
    tmp.replace(path)


def _append(file: IO[str], record: Record) -> None:
    file.write(json.dumps(record, ensure_ascii=False, allow_nan=False) + "\n")
    file.flush()
    os.fsync(file.fileno())


def run_campaign(
    campaign: Campaign,
    out: Path,
    executor: Executor,
    *,
    on_start: Callable[[int, list[Record]], None] | None = None,
    on_record: Callable[[Record], None] | None = None,
    window: int = 1,
) -> CampaignRun:
    """Run every rollout of `campaign` without a record in `out` on `executor`.

    At most `window` rollouts are submitted at a time (twice the workers keeps a
    pool busy): a record reaches the disk as soon as its rollout ends, and a
    killed run loses only the rollouts that were running.

    `on_start(pending, done)` is called once the grid is known, `on_record` after
    each new record is on disk.
    """
    sources = campaign.sources()
    keys = campaign.rollouts(sources)
    out.mkdir(parents=True, exist_ok=True)
    _check_settings(out, _settings(campaign, sources))
    path = out / ROLLOUTS
    on_disk = {r["id"]: r for r in resume_records(path)}
    by_spec = {s.path: s for s in sources}
    pending = [k for k in keys if k.id not in on_disk]
    if on_start is not None:
        on_start(len(pending), [on_disk[k.id] for k in keys if k.id in on_disk])
    new: dict[str, Record] = {}
    lost: list[str] = []
    queue = iter(pending)
    running: dict[Future[Record], RolloutKey] = {}

    def submit() -> None:
        key = next(queue, None)
        if key is not None:
            job = RolloutJob(key, by_spec[key.spec], campaign.traffic, campaign.onset)
            running[executor.submit(run_rollout, job)] = key

    with path.open("a", encoding="utf-8", newline="\n") as file:
        for _ in range(max(window, 1)):  # a bounded window: each record is on disk soon
            submit()
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                key = running.pop(future)
                submit()
                try:
                    record = future.result()  # run_rollout itself never raises
                except Exception as error:  # the executor's: a worker died, a cluster left
                    lost.append(f"{key.id} ({type(error).__name__}: {error})")
                    continue
                _append(file, record)
                new[record["id"]] = record
                if on_record is not None:
                    on_record(record)
    if lost:
        raise CampaignError(f"{len(lost)} rollout(s) lost to the executor, first {lost[0]}; "
                            "rerun the same command to run them")
    records = [on_disk.get(k.id) or new[k.id] for k in keys]
    return CampaignRun(records, ran=len(new), errors=sum(r.get("error") is not None
                                                         for r in records))

