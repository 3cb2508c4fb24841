"""``rtaa bench``: run a campaign, and ``rtaa bench report DIR``: rebuild its tables.

The simulator stack is imported inside the commands, so ``rtaa check`` does not
pay for it. Axis options take comma-separated lists (``--methods none,rtaa``);
integer axes also take ranges (``--seeds 0-9``). A bad option, campaign, executor
or results directory raises its `rtaa.errors` class, which the ``rtaa`` command
reports with its exit code (`rtaa.cli.EXIT_CODES`).
"""

from __future__ import annotations

import os
import signal
import time
from collections import Counter
from pathlib import Path
from typing import Annotated, Any

import typer

from rtaa.errors import ConfigError, ReportError, UnknownName

__all__ = ["bench_app"]

EXIT_USAGE = 2
"""The exit code of an output that cannot be written (as `rtaa.cli`'s)."""

bench_app = typer.Typer(
    help="Run the method's benchmark campaign, or rebuild its report.",
    no_args_is_help=False,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _fail(message: str) -> None:
    """Say why an output cannot be written, and exit 2."""
    typer.echo(f"rtaa: error: {message}", err=True)
    raise typer.Exit(EXIT_USAGE)


def _names(value: str | None) -> tuple[str, ...] | None:
    if value is None:
        return None
    return tuple(n.strip() for n in value.split(",") if n.strip())


def _ints(value: str | None, option: str) -> tuple[int, ...] | None:
    """'0-2,5' → (0, 1, 2, 5); `ConfigError` for anything else."""
    if value is None:
        return None
    found: list[int] = []
    for part in _names(value) or ():
        try:
            lo, _, hi = part.partition("-") if not part.startswith("-") else (part, "", "")
            found += range(int(lo), int(hi) + 1) if hi else [int(lo)]
        except ValueError:
            raise ConfigError(
                f"{option} takes integers and ranges such as 0-2,5; found {part!r}") from None
    return tuple(found)


Axis = Annotated[str | None, typer.Option(show_default=False)]


@bench_app.callback(invoke_without_command=True)
def bench(
    ctx: typer.Context,
    campaign_file: Annotated[
        Path | None, typer.Option("--campaign", help="A campaign file (TOML); options override it.",
                                  show_default=False)] = None,
    specs: Annotated[str | None, typer.Option(
        "--specs", help="Mission files, comma-separated (default: the three shipped layouts).",
        show_default=False)] = None,
    seeds: Annotated[str | None, typer.Option(
        "--seeds", help="Seeds, e.g. 0-2 or 0,4,7 (default 0-2).", show_default=False)] = None,
    methods: Annotated[str | None, typer.Option(
        "--methods", help="Methods (default all seven): none, current-state, platform-only, "
        "orca, simplex, rtaa, rtaa-mpc.", show_default=False)] = None,
    densities: Annotated[str | None, typer.Option(
        "--densities", help="Traffic densities: nominal, dense (2x the vehicles on the same "
        "road). Default both.", show_default=False)] = None,
    horizons: Annotated[str | None, typer.Option(
        "--horizons", help="H of the horizon ablation and the fault-free FRR runs (default "
        "1,2,4,6,8; 'none' runs neither).", show_default=False)] = None,
    faults: Annotated[str | None, typer.Option(
        "--faults", help="Fault types: checkpoint, restricted, infeasibility (default all).",
        show_default=False)] = None,
    durations: Annotated[str | None, typer.Option(
        "--durations", help="Fault durations: persistent, partial (default both).",
        show_default=False)] = None,
    traffic: Annotated[str | None, typer.Option(
        "--traffic", help="Traffic model of the predicting monitors (default rss).",
        show_default=False)] = None,
    planners: Annotated[str | None, typer.Option(
        "--planners", "--planner", help="Command sources, registered planners (default rule).",
        show_default=False)] = None,
    out: Annotated[Path, typer.Option(
        "--out", help="Results directory (rerun the same command to resume a killed run).")
    ] = Path("results/bench"),
    executor: Annotated[str, typer.Option(
        "--executor", help="serial, process or ray (needs the ray extra).")] = "process",
    jobs: Annotated[int | None, typer.Option(
        "--jobs", "-j", help="Worker processes (default: the CPU count).",
        show_default=False)] = None,
    address: Annotated[str | None, typer.Option(
        "--address", help="With --executor ray: join the Ray cluster there.",
        show_default=False)] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Run a campaign grid (methods x specs x fault schedules x densities x seeds), write
    rollouts.jsonl, the four tables and the figures into --out."""
    if ctx.invoked_subcommand is not None:
        return
    from rtaa.bench.executors import EXECUTORS, make_executor
    from rtaa.bench.grid import Campaign, campaign_from, load_campaign

    if executor not in EXECUTORS:
        raise UnknownName("executor", executor, EXECUTORS, "known")
    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs must be at least 1, found {jobs}")
    h = () if horizons == "none" else _ints(horizons, "--horizons")
    overrides: dict[str, Any] = {
        "specs": _names(specs), "seeds": _ints(seeds, "--seeds"), "methods": _names(methods),
        "densities": _names(densities), "horizons": h, "faults": _names(faults),
        "durations": _names(durations), "traffic": traffic, "planners": _names(planners),
    }
    campaign: Campaign = (load_campaign(campaign_file, **overrides) if campaign_file
                          else campaign_from({}, "", **overrides))
    keys = campaign.rollouts()
    workers = jobs or os.cpu_count() or 1
    pool = make_executor(executor, workers, address)
    started = time.perf_counter()
    # A kill (SIGTERM) ends the run as Ctrl-C does: the queued rollouts are dropped and
    # the workers stop after their current one, instead of running on orphaned.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        window = 1 if executor == "serial" else 2 * workers
        run = _run_with_progress(campaign, out, pool, len(keys), quiet, window)
    finally:  # an interrupt or an error: drop the queued rollouts, keep what is on disk
        signal.signal(signal.SIGTERM, previous)
        pool.shutdown(wait=False, cancel_futures=True)
    wall = time.perf_counter() - started
    typer.echo(f"{len(run.records)} rollouts in {out} ({run.ran} run now, "
               f"{len(run.records) - run.ran} resumed) in {wall:.0f} s wall, "
               f"{executor} executor, {workers if executor != 'serial' else 1} job(s); "
               f"{run.errors} raised")
    typer.echo(_time_split(run.records))
    _report(out, run.records, quiet)


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _run_with_progress(
    campaign: Any, out: Path, pool: Any, total: int, quiet: bool, window: int
) -> Any:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from rtaa.bench.campaign import run_campaign

    console = Console(stderr=True)
    outcomes: dict[str, list[bool]] = {}
    columns = (TextColumn("rollouts"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TextColumn("ETA"), TimeRemainingColumn(), TextColumn("{task.fields[rates]}"))
    with Progress(*columns, console=console, disable=quiet or not console.is_terminal) as bar:
        task = bar.add_task("campaign", total=total, rates="")

        def rates() -> str:
            return " · ".join(f"{m} {sum(v) / len(v):.2f}" for m, v in outcomes.items())

        def on_start(pending: int, done: list[dict[str, Any]]) -> None:
            for r in done:
                outcomes.setdefault(r["method"], []).append(bool(r.get("success")))
            bar.update(task, completed=total - pending, rates=rates())

        def on_record(record: dict[str, Any]) -> None:
            outcomes.setdefault(record["method"], []).append(bool(record.get("success")))
            bar.update(task, advance=1, rates=rates())

        try:
            return run_campaign(campaign, out, pool, on_start=on_start, on_record=on_record,
                                window=window)
        except KeyboardInterrupt:
            typer.echo(f"rtaa: interrupted; {out / 'rollouts.jsonl'} holds every finished "
                       "rollout: rerun the same command to continue", err=True)
            raise typer.Exit(130) from None


def _time_split(records: list[dict[str, Any]]) -> str:
    """The mean time per rollout, split into simulation, monitor, fallback and oracle."""
    parts = Counter[str]()
    timed = [r["timing"] for r in records if r.get("error") is None and "sim_s" in r["timing"]]
    for t in timed:
        parts.update({k: v for k, v in t.items()})
    n = max(len(timed), 1)
    return ("time per rollout (mean of {}): {:.2f} s wall = simulation {:.2f} + monitor {:.3f} + "
            "fallback {:.3f} + oracle {:.2f}; {:.2f} s of CPU").format(
                len(timed), parts["wall_s"] / n, parts["sim_s"] / n, parts["monitor_s"] / n,
                parts["fallback_s"] / n, parts["oracle_s"] / n, parts["cpu_s"] / n)


def _report(out: Path, records: list[dict[str, Any]], quiet: bool) -> None:
    from rtaa.bench.report import build_report

    try:
        build_report(records, out)
    except OSError as error:
        _fail(f"cannot write the report into {out}: {error.strerror or error}")
    if not quiet:
        typer.echo(f"tables and figures in {out} (summary: {out / 'summary.md'})")


@bench_app.command("report")
def report(
    directory: Annotated[Path, typer.Argument(help="A results directory of `rtaa bench`.",
                                              show_default=False)],
) -> None:
    """Rebuild the tables and figures of a results directory from its rollouts.jsonl,
    without running anything."""
    from rtaa.bench.campaign import ROLLOUTS
    from rtaa.bench.records import load_records

    path = directory / ROLLOUTS
    if not path.is_file():
        raise ReportError(f"{path} not found: is {directory} a results directory of `rtaa bench`?")
    records = load_records(path)
    if not records:
        raise ReportError(f"{path} holds no rollout yet")
    _report(directory, records, quiet=False)
