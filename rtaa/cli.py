"""The `rtaa` command line: check, fmt, graph, run (and bench as it lands).

Exit codes, for every command: 0 success (warnings allowed), 1 the input has
errors (or, for ``fmt --check``, would be reformatted), 2 usage error or an
unreadable file, 3 an internal error (a bug in rtaa: please report it).
No input makes rtaa print a Python traceback; set ``RTAA_DEBUG=1`` to see one
for an internal error.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import typer

from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.compile import CheckResult, check_file
from rtaa.spec.diagnostics import SpecError, did_you_mean, render
from rtaa.spec.dot import to_dot
from rtaa.spec.feasibility import Progress, lower_bound
from rtaa.spec.format import format_text
from rtaa.spec.parser import read_source

__all__ = ["app", "main"]

EXIT_OK, EXIT_ERRORS, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3

app = typer.Typer(
    name="rtaa",
    help="Mission-level runtime assurance for autonomous driving.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

Files = Annotated[
    list[Path], typer.Argument(help="One or more .mission files.", show_default=False)
]


def _exit_code(results: list[CheckResult]) -> int:
    if any(d.code == "E-IO" for r in results for d in r.diagnostics):
        return EXIT_USAGE
    return EXIT_OK if all(r.ok for r in results) else EXIT_ERRORS


def _summary(result: CheckResult) -> list[str]:
    """The verdict and the automaton's size, for a file that compiled."""
    mission = result.mission
    assert mission is not None
    lines = [f"mission {mission.name}: feasible" if result.ok else f"mission {mission.name}"]
    for ob in lower_bound(mission, Progress.at_start(mission)):
        lines.append(
            f"  {ob.subject}: needs ≥ {ob.needed:.4g} {ob.unit} of {ob.available:.4g} {ob.unit}"
            f" (margin {ob.margin:+.4g} {ob.unit})"
        )
    automaton = MissionAutomaton.from_mission(mission)
    size = automaton.size
    lines.append(
        f"  automaton: {len(automaton.components)} components, "
        f"{size.locations_sum} locations ({size.locations_product} location tuples), "
        f"{size.transitions} transitions"
    )
    return lines


@app.command()
def check(
    files: Files,
    output_format: Annotated[
        str, typer.Option("--format", help="Output format: text or json.")
    ] = "text",
    summary: Annotated[
        bool, typer.Option("--summary", help="Also print the feasibility bound and automaton size.")
    ] = False,
) -> None:
    """Check .mission files: diagnostics and the static feasibility verdict.

    A 'fallback' block must name a registered fallback. Exits 0 when every file
    is clean or has warnings only, 1 when any has errors (including an
    infeasible mission), 2 when a file cannot be read.
    """
    if output_format not in ("text", "json"):
        _usage(f"--format must be 'text' or 'json', not {output_format!r}")
    kinds = _fallback_kinds()
    results = [check_file(path, kinds) for path in files]
    if output_format == "json":
        objects = [d.to_json() for r in results for d in r.diagnostics]
        typer.echo(json.dumps(objects, indent=2, ensure_ascii=False))
        raise typer.Exit(_exit_code(results))
    errors = warnings = 0
    for result in results:
        if result.diagnostics:
            typer.echo(render(result.diagnostics, result.source))
        errors += sum(d.code.startswith("E-") for d in result.diagnostics)
        warnings += sum(d.code.startswith("W-") for d in result.diagnostics)
        verdict = "ok" if result.ok else "FAILED"
        typer.echo(f"{result.file}: {verdict}")
        if summary and result.mission is not None:
            typer.echo("\n".join(_summary(result)))
    typer.echo(f"{len(results)} file(s): {errors} error(s), {warnings} warning(s)")
    raise typer.Exit(_exit_code(results))


@app.command()
def fmt(
    files: Files,
    check_only: Annotated[
        bool, typer.Option("--check", help="Change nothing; exit 1 if a file would change.")
    ] = False,
) -> None:
    """Rewrite .mission files in the canonical format (comments are kept)."""
    code = EXIT_OK
    for path in files:
        try:
            text = read_source(path)
            formatted = format_text(text, str(path))
        except SpecError as err:
            typer.echo(render(err.diagnostics, err.source))
            is_io = any(d.code == "E-IO" for d in err.diagnostics)
            code = max(code, EXIT_USAGE if is_io else EXIT_ERRORS)
            continue
        if formatted == text:
            continue
        if check_only:
            typer.echo(f"would reformat {path}")
            code = max(code, EXIT_ERRORS)
        else:
            _write_atomically(path, formatted)
            typer.echo(f"reformatted {path}")
    raise typer.Exit(code)


@app.command()
def graph(
    file: Annotated[Path, typer.Argument(help="A .mission file.", show_default=False)],
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Write the DOT here instead of stdout.")
    ] = None,
) -> None:
    """Print the mission's predicate automaton as Graphviz DOT."""
    result = check_file(file)
    if result.mission is None:
        typer.echo(render(result.diagnostics, result.source), err=True)
        raise typer.Exit(_exit_code([result]) or EXIT_ERRORS)
    dot = to_dot(MissionAutomaton.from_mission(result.mission))
    if output is None:
        typer.echo(dot)
    else:
        _write_atomically(output, dot)


@app.command()
def run(
    file: Annotated[Path, typer.Argument(help="A .mission file.", show_default=False)],
    faults: Annotated[
        str, typer.Option("--faults", help="A fault schedule of the file, or 'none'.")
    ] = "none",
    seed: Annotated[int, typer.Option("--seed", help="Episode seed (traffic, fault timing).")] = 0,
    steps: Annotated[
        int | None,
        typer.Option("--steps", help="Decision steps (default: until the episode ends, ≤ 60)."),
    ] = None,
    monitor: Annotated[str, typer.Option("--monitor", help="A registered monitor.")] = "none",
    fallback: Annotated[
        str | None,
        typer.Option(
            "--fallback",
            help="A registered fallback, run (and verified by the monitor) when the monitor "
            "rejects (default: the file's 'fallback' block).",
            show_default=False,
        ),
    ] = None,
    horizon: Annotated[
        int | None, typer.Option("--horizon", help="Override the monitor horizon H.")
    ] = None,
    traffic: Annotated[
        str | None,
        typer.Option(
            "--traffic",
            help="Other vehicles as predicting monitors see them: 'highway-env' (sound "
            "reachable sets, the default) or 'nominal' (constant velocity, in lane).",
        ),
    ] = None,
    trace: Annotated[
        Path | None, typer.Option("--trace", help="Write one JSON line per decision here.")
    ] = None,
    video: Annotated[
        Path | None, typer.Option("--video", help="Record the episode as .gif (or .mp4).")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Run one episode: planner, fault injection, monitor and fallback; print the verdict.

    On a rejection the fallback runs once the monitor has checked its plan;
    otherwise the emergency law brakes in lane. Exits 0 when the episode ran
    (whatever its outcome), 1 when the file has errors, 2 for an unreadable
    file, an unknown schedule, monitor or fallback, or bad options.
    """
    # The simulator stack (highway-env, pygame) is imported here, not at the top,
    # so that check, fmt and graph start in a fraction of the time.
    from rtaa.sim import runner as sim

    fallbacks = sim.available_fallbacks()
    if fallback is not None and fallback not in fallbacks:
        _usage(_unknown("fallback", fallback, fallbacks, "registered"))
    # --fallback replaces the file's choice, so the file's kind need not be registered.
    result = check_file(file, _fallback_kinds() if fallback is None else None)
    if result.mission is None or not result.ok:
        typer.echo(render(result.diagnostics, result.source), err=True)
        raise typer.Exit(_exit_code([result]) or EXIT_ERRORS)
    mission = result.mission
    schedules = [s.name for s in mission.schedules]
    if faults != "none" and faults not in schedules:
        _usage(_unknown("fault schedule", faults, schedules, f"in {file}", extra="none"))
    monitors = sim.available_monitors()
    if monitor not in monitors:
        _usage(_unknown("monitor", monitor, monitors, "registered"))
    from rtaa.model.reachable import TRAFFIC_MODELS

    if traffic is not None and traffic not in TRAFFIC_MODELS:
        _usage(_unknown("traffic model", traffic, sorted(TRAFFIC_MODELS), "known"))
    for name, value in (("--steps", steps), ("--horizon", horizon)):
        if value is not None and value < 1:
            _usage(f"{name} must be at least 1, found {value}")
    if video is not None:
        problem = _video_problem(video)
        if problem:
            _usage(problem)
    settings = sim.RunSettings(
        schedule=None if faults == "none" else faults,
        seed=seed, steps=steps, monitor=monitor, horizon=horizon, traffic=traffic,
        fallback=fallback,
    )  # fmt: skip
    if video is not None:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # headless frames
    episode = sim.Episode(mission, settings, render=video is not None)
    outcome = _run_episode(episode, trace, video, quiet)
    kind = fallback or mission.fallback.kind
    label = f"{mission.name} [faults {faults}, seed {seed}, monitor {monitor}, fallback {kind}]"
    typer.echo(f"{label}: {outcome.verdict()}")


def _fallback_kinds() -> list[str]:
    """The registered fallbacks' names (what a ``fallback`` block may name)."""
    from rtaa.fallback import FALLBACKS

    return sorted(FALLBACKS)


def _unknown(kind: str, name: str, known: Sequence[str], where: str, extra: str = "") -> str:
    choices = [*known, extra] if extra else list(known)
    hint = did_you_mean(name, choices)
    listed = ", ".join(choices) or "none"
    return f"no {kind} named {name!r} {where}" + (f"; {hint}" if hint else "") + f" ({listed})"


def _video_problem(path: Path) -> str | None:
    """Why `path` cannot be written as a video here, or None."""
    suffix = path.suffix.lower()
    if suffix == ".gif":
        return None
    if suffix == ".mp4":
        if importlib.util.find_spec("imageio_ffmpeg") is None:
            return (
                "writing .mp4 needs imageio's ffmpeg plugin, which is not installed "
                "(pip install imageio-ffmpeg); write a .gif instead"
            )
        return None
    return f"--video must end in .gif or .mp4, found {path.name!r}"


def _run_episode(episode: Any, trace: Path | None, video: Path | None, quiet: bool) -> Any:
    """Drive `episode` with a progress bar, writing the trace line by line and the video."""
    from rich.console import Console
    from rich.progress import Progress

    from rtaa.sim.trace import TraceWriter

    frames: list[Any] = []
    console = Console(stderr=True)
    try:
        writer = TraceWriter(trace) if trace is not None else None
    except OSError as err:
        _usage(f"cannot write the trace {trace}: {err.strerror or err}")
    with Progress(console=console, transient=True, disable=quiet or not console.is_terminal) as bar:
        task = bar.add_task("running", total=episode.limit)

        def on_step(record: Any) -> None:
            if writer is not None:
                writer.write(record)
            if video is not None:
                frames.append(episode.render())
            bar.advance(task)

        def on_start() -> None:
            if video is not None:
                frames.append(episode.render())  # the start, before the first decision

        try:
            outcome = episode.run(on_step, on_start=on_start)
        finally:
            if writer is not None:
                writer.close()
    if video is not None:
        _write_video(video, frames, fps=float(episode.world.metadata.get("render_fps", 2)))
    return outcome


def _write_video(path: Path, frames: list[Any], fps: float) -> None:
    import imageio.v2 as imageio_v2
    import imageio.v3 as iio
    import numpy as np

    stack = np.stack(frames)
    try:
        if path.suffix.lower() == ".gif":
            iio.imwrite(path, stack, extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            imageio_v2.mimwrite(path, list(stack), format="FFMPEG", fps=fps)
    except OSError as err:
        _usage(f"cannot write the video {path}: {err.strerror or err}")


def _write_atomically(path: Path, text: str) -> None:
    """Replace `path` with `text` so a crash never leaves half a file."""
    directory = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _usage(message: str) -> None:
    typer.echo(f"rtaa: error: {message}", err=True)
    raise typer.Exit(EXIT_USAGE)


def main() -> None:
    """Console entry point: run the app, turning any internal error into exit 3."""
    try:
        app()
    except SystemExit:
        raise
    except KeyboardInterrupt:
        typer.echo("rtaa: interrupted", err=True)
        sys.exit(130)
    except Exception as err:  # a bug: report it without a traceback wall
        if os.environ.get("RTAA_DEBUG"):
            raise
        typer.echo(
            f"rtaa: internal error: {type(err).__name__}: {err}\n"
            "This is a bug in rtaa; rerun with RTAA_DEBUG=1 to see the traceback.",
            err=True,
        )
        sys.exit(EXIT_INTERNAL)


if __name__ == "__main__":
    main()
