"""The `rtaa` command line: check, fmt, graph, export, lsp, run, replay and bench.

Exit codes, for every command: 0 success (warnings allowed), 1 the input has
errors (or, for ``fmt --check``, would be reformatted), 2 usage error, an
unreadable file or an error of the environment (a full disk, an unwritable
place, no C compiler), 3 an internal error (a bug in rtaa: please report it),
130 interrupted. Each `rtaa.errors` class has its code in one table,
`EXIT_CODES`: an error raised under any command, ``rtaa bench`` included, is
one message on stderr and that code.
No input makes rtaa print a Python traceback; set ``RTAA_DEBUG=1`` to see one.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from rtaa.bench.cli import bench_app
from rtaa.errors import (
    CampaignError,
    CompilerFailed,
    CompilerUnavailable,
    ConfigError,
    ExecutorUnavailable,
    MonitorCheckError,
    PolicyError,
    RegistrationError,
    ReplayError,
    ReportError,
    RtaaError,
    SourceUnreadable,
    SpecError,
    TraceUnreadable,
    UnknownName,
)
from rtaa.outputs import environment_message, interrupted_message, output_problem, write_text
from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.compile import CheckResult, check_file
from rtaa.spec.diagnostics import render
from rtaa.spec.dot import to_dot
from rtaa.spec.feasibility import Progress, lower_bound
from rtaa.spec.format import format_text
from rtaa.spec.parser import read_source

__all__ = ["EXIT_CODES", "app", "exit_code", "main"]

EXIT_OK, EXIT_ERRORS, EXIT_USAGE, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130

EXIT_CODES: dict[type[RtaaError], int] = {
    # the input has errors
    SpecError: EXIT_ERRORS,
    ReplayError: EXIT_ERRORS,
    MonitorCheckError: EXIT_ERRORS,
    # usage: a name, an option or a file that cannot be used
    UnknownName: EXIT_USAGE,
    ConfigError: EXIT_USAGE,
    SourceUnreadable: EXIT_USAGE,
    TraceUnreadable: EXIT_USAGE,
    PolicyError: EXIT_USAGE,
    CampaignError: EXIT_USAGE,
    ReportError: EXIT_USAGE,
    # the environment
    CompilerUnavailable: EXIT_USAGE,
    CompilerFailed: EXIT_USAGE,
    ExecutorUnavailable: EXIT_USAGE,
    # a bug: rtaa's, or a plugin's that registers a name twice
    RegistrationError: EXIT_INTERNAL,
    RtaaError: EXIT_INTERNAL,
}
"""The exit code of each `rtaa.errors` class; an error's most derived class listed decides."""


def exit_code(error: RtaaError) -> int:
    """The exit code of `error` (`EXIT_CODES`)."""
    return next(EXIT_CODES[c] for c in type(error).__mro__ if c in EXIT_CODES)


def _report(error: RtaaError) -> None:
    """Say `error` on stderr: a spec's diagnostics as a compiler prints them, any other
    error on one line (then its hint, if it has one)."""
    if isinstance(error, SpecError):
        typer.echo(str(error), err=True)
        return
    hint = getattr(error, "hint", None)
    _say(" ".join(str(error).split()) + (f"\n = hint: {hint}" if hint else ""))


class _ReportingGroup(TyperGroup):
    """The root command group: an `RtaaError` under any command (``rtaa bench`` too)
    is reported (`_report`) and exits with its code (`EXIT_CODES`), never a traceback."""

    def invoke(self, ctx: Any) -> Any:
        """Run the command; an `RtaaError` becomes its message and its exit code."""
        try:
            return super().invoke(ctx)
        except RtaaError as error:
            if os.environ.get("RTAA_DEBUG"):
                raise
            _report(error)
            raise typer.Exit(exit_code(error)) from None


app = typer.Typer(
    cls=_ReportingGroup,
    name="rtaa",
    help="Mission-level runtime assurance for autonomous driving.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


app.add_typer(bench_app, name="bench")


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"rtaa {version('rtaa')}")
        raise typer.Exit(EXIT_OK)


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    """Mission-level runtime assurance for autonomous driving."""


Files = Annotated[
    list[Path], typer.Argument(help="One or more .mission files.", show_default=False)
]


def _exit_code(results: list[CheckResult]) -> int:
    """The exit code of checked files: an unreadable one's, else one with errors', else 0."""
    if any(d.code == "E-IO" for r in results for d in r.diagnostics):
        return EXIT_CODES[SourceUnreadable]
    return EXIT_OK if all(r.ok for r in results) else EXIT_CODES[SpecError]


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
            code = max(code, exit_code(err))
            continue
        if formatted == text:
            continue
        if check_only:
            typer.echo(f"would reformat {path}")
            code = max(code, EXIT_ERRORS)
        else:
            try:
                _write_atomically(path, formatted)
            except OSError as err:
                _say(f"cannot rewrite {path}: {environment_message(err)}")
                code = max(code, EXIT_USAGE)
                continue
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
        try:
            _write_atomically(output, dot)
        except OSError as err:
            _usage(f"cannot write {output}: {environment_message(err)}")


@app.command()
def export(
    file: Annotated[Path, typer.Argument(help="A .mission file.", show_default=False)],
    to: Annotated[str, typer.Option("--to", help="Target language: stl (RTAMT).")] = "stl",
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Write here instead of stdout.")
    ] = None,
) -> None:
    """Print the mission's rules in another tool's language (stl: RTAMT discrete-time STL).

    A rule the target cannot express is named with its file:line:col and left
    out. Exits 0 when every rule was exported, 1 when the file has errors or a
    rule has no form in the target (the others are still written), 2 for an
    unreadable file or a bad option.
    """
    from rtaa.spec.export import TARGETS
    from rtaa.spec.export import export as export_mission

    if to not in TARGETS:
        raise UnknownName("export target", to, TARGETS, "known")
    result = check_file(file, _fallback_kinds())
    if result.mission is None or not result.ok:
        typer.echo(render(result.diagnostics, result.source), err=True)
        raise typer.Exit(_exit_code([result]) or EXIT_ERRORS)
    exported = export_mission(result, to)
    if output is None:
        typer.echo(exported.text, nl=False)
    else:
        try:
            _write_atomically(output, exported.text)
        except OSError as err:
            _usage(f"cannot write {output}: {environment_message(err)}")
    for problem in exported.problems:
        typer.echo(f"{problem}", err=True)
    raise typer.Exit(EXIT_ERRORS if exported.problems else EXIT_OK)


@app.command()
def lsp() -> None:
    """Run the language server of .mission files on standard input and output.

    Needs the optional extra: pip install 'rtaa[lsp]'. Exits 2 without it.
    """
    try:
        from rtaa.lsp.server import serve
    except ImportError as err:
        _usage(f"the language server needs pygls ({err.name or err} is missing): "
               "pip install 'rtaa[lsp]'")  # fmt: skip
    serve()


@app.command()
def replay(
    trace: Annotated[Path, typer.Argument(help="A trace (rtaa run --trace).", show_default=False)],
    monitor: Annotated[str | None, typer.Option("--monitor", help="Another monitor.")] = None,
    horizon: Annotated[int | None, typer.Option("--horizon", help="Another horizon H.")] = None,
    traffic: Annotated[str | None, typer.Option("--traffic", help="Another traffic model.")] = None,
    spec: Annotated[
        Path | None, typer.Option("--spec", help="The spec it was recorded with (default: "
                                  "the file its header names).")
    ] = None,
) -> None:
    """Judge every recorded decision of a trace again, without simulating.

    Any setting not given is the recorded one. Prints the decisions that change
    (the new first violation, its k and margin) and the rejections before and
    after. Exits 0 when the trace was replayed, 1 when the trace or its spec cannot be
    used, 2 for an unreadable file or a bad option.
    """
    from rtaa.replay import check_options
    from rtaa.replay import replay as replay_trace

    check_options(monitor, horizon, traffic)
    typer.echo(replay_trace(trace, monitor, horizon, traffic, spec).report())


@app.command()
def run(
    file: Annotated[Path, typer.Argument(help="A .mission file.", show_default=False)],
    faults: Annotated[
        str, typer.Option("--faults", help="A fault schedule of the file, or 'none'.")
    ] = "none",
    seed: Annotated[int, typer.Option("--seed", help="Episode seed (traffic, fault timing).")] = 0,
    steps: Annotated[
        int | None,
        typer.Option("--steps", help="Decision steps (default: until the episode ends, at "
                     "most the mission's step limit, 1.5 × its time budget)."),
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
            help="Other vehicles as predicting monitors see them: 'rss' (responsibility-"
            "aware bounds, the default), 'highway-env' (every vehicle's worst case over the "
            "horizon) or 'nominal' (constant velocity, in lane; not sound).",
        ),
    ] = None,
    trace: Annotated[
        Path | None, typer.Option("--trace", help="Write one JSON line per decision here.")
    ] = None,
    video: Annotated[
        Path | None, typer.Option("--video", help="Record the episode as .gif (or .mp4).")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    deadline: Annotated[
        float | None,
        typer.Option(
            "--deadline",
            help="The fallback's wall-clock deadline, ms (default: the file's 'fallback' "
            "block). 'inf' records solve times without enforcing one, so that the "
            "episode does not depend on the machine's load.",
            show_default=False,
        ),
    ] = None,
    planner: Annotated[
        str,
        typer.Option(
            "--planner",
            help="The command source: a registered planner ('rule', the rule-based mission "
            "planner; 'dqn', the shipped DQN pilot).",
        ),
    ] = "rule",
    policy: Annotated[
        Path | None,
        typer.Option(
            "--policy",
            help="Drive with your own Stable-Baselines3 model (a .zip trained on the pilot's "
            "spaces, see rtaa.sim.policy) instead of --planner. WARNING: loading an SB3 file "
            "unpickles Python objects, which can run arbitrary code: it is done only with "
            "--trust. Needs the optional extra rtaa[learn].",
            show_default=False,
        ),
    ] = None,
    trust: Annotated[
        bool,
        typer.Option(
            "--trust",
            help="Allow --policy to unpickle (and so run) code from its file. Only for a "
            "file you made or trust.",
        ),
    ] = False,
) -> None:
    """Run one episode: planner, fault injection, monitor and fallback; print the verdict.

    On a rejection the fallback runs once the monitor has checked its plan;
    otherwise the emergency law brakes in lane. Exits 0 when the episode ran
    (whatever its outcome), 1 when the file has errors, 2 for an unreadable
    file, an unknown schedule, monitor, fallback or planner, a --policy without
    --trust or that cannot be loaded, or bad options.
    """
    if policy is not None and not trust:
        _usage(
            f"--policy {policy}: loading a Stable-Baselines3 file unpickles Python objects, "
            "which can run arbitrary code; add --trust if you made or trust this file"
        )
    if policy is not None and planner != "rule":
        _usage("give --planner or --policy, not both")
    # The simulator stack (highway-env, pygame) is imported here, not at the top,
    # so that check, fmt and graph start in a fraction of the time.
    from rtaa.sim import runner as sim

    # The settings check every name and value they hold, once (`RunSettings`).
    settings = sim.RunSettings(
        schedule=None if faults == "none" else faults,
        seed=seed, steps=steps, monitor=monitor, horizon=horizon, traffic=traffic,
        fallback=fallback, planner=planner,
        deadline=None if deadline is None else deadline / 1e3,
    )  # fmt: skip
    # --fallback replaces the file's choice, so the file's kind need not be registered.
    result = check_file(file, _fallback_kinds() if fallback is None else None)
    if result.mission is None or not result.ok:
        typer.echo(render(result.diagnostics, result.source), err=True)
        raise typer.Exit(_exit_code([result]) or EXIT_ERRORS)
    mission = result.mission
    schedules = [s.name for s in mission.schedules]
    if faults != "none" and faults not in schedules:
        raise UnknownName("fault schedule", faults, [*schedules, "none"], f"in {file}")
    if trace is not None and (problem := output_problem(trace, "the trace")) is not None:
        _usage(problem)
    if video is not None:
        problem = _video_problem(video) or output_problem(video, "the video")
        if problem:
            _usage(problem)
    source = _command_source(mission, planner, policy)
    if video is not None:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # headless frames
    episode = sim.Episode(mission, settings, render=video is not None, planner=source)
    from rtaa.sim.trace import trace_header

    header = trace_header(str(file), result.source or "", mission.name, settings)
    outcome = _run_episode(episode, trace, video, quiet, header)
    kind = fallback or mission.fallback.kind
    # The rule planner is the default command source; any other is named first.
    driver = f"policy {policy.name}, " if policy is not None else ""
    driver = driver or ("" if planner == "rule" else f"planner {planner}, ")
    label = (
        f"{mission.name} [{driver}faults {faults}, seed {seed}, monitor {monitor}, "
        f"fallback {kind}]"
    )
    typer.echo(f"{label}: {outcome.verdict()}")


def _command_source(mission: Any, planner: str, policy: Path | None) -> Any:
    """The planner to drive with (the caller has checked --trust); `PolicyError` for a
    policy file that cannot be loaded, or a shipped network that is missing."""
    from rtaa.sim.dqn import Sb3Planner
    from rtaa.sim.planner import PLANNERS

    if policy is not None:
        return Sb3Planner(mission, policy, trust=True)
    return PLANNERS.lookup(planner)(mission)


def _fallback_kinds() -> list[str]:
    """The registered fallbacks' names (what a ``fallback`` block may name)."""
    from rtaa.fallback import FALLBACKS

    return sorted(FALLBACKS)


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


def _run_episode(
    episode: Any, trace: Path | None, video: Path | None, quiet: bool, header: Any = None
) -> Any:
    """Drive `episode` with a progress bar, writing the trace line by line and the video."""
    from rich.console import Console
    from rich.progress import Progress

    from rtaa.sim.trace import TraceWriter

    frames: list[Any] = []
    decisions, failed = [0], [False]
    console = Console(stderr=True)
    try:
        writer = TraceWriter(trace, header) if trace is not None else None
    except OSError as err:
        _usage(f"cannot write the trace {trace}: {err.strerror or err}")
    with Progress(console=console, transient=True, disable=quiet or not console.is_terminal) as bar:
        task = bar.add_task("running", total=episode.limit)

        def on_step(record: Any) -> None:
            if writer is not None:
                try:
                    writer.write(record)
                except OSError as err:
                    failed[0] = True
                    _usage(f"cannot write the trace {trace}: {environment_message(err)}")
            decisions[0] += 1
            if video is not None:
                frames.append(episode.render())
            bar.advance(task)

        def on_start() -> None:
            if video is not None:
                frames.append(episode.render())  # the start, before the first decision

        try:
            outcome = episode.run(on_step, on_start=on_start)
        except KeyboardInterrupt:
            # Said here: the command-line framework swallows a KeyboardInterrupt silently.
            typer.echo(f"rtaa: {interrupted_message(decisions[0], writer is not None)}", err=True)
            raise typer.Exit(EXIT_INTERRUPTED) from None
        finally:
            if writer is not None:
                _close(writer, trace, reported=failed[0])
    if video is not None:
        _write_video(video, frames, fps=float(episode.world.metadata.get("render_fps", 2)))
    return outcome


def _close(writer: Any, trace: Path | None, reported: bool) -> None:
    """Close the trace; a failure to flush it is reported unless a write's already was."""
    try:
        writer.close()
    except OSError as err:
        if not reported:
            _usage(f"cannot write the trace {trace}: {environment_message(err)}")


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
    """Replace `path` with `text` (see `rtaa.outputs.write_text`)."""
    write_text(path, text)


def _say(message: str) -> None:
    typer.echo(f"rtaa: error: {message}", err=True)


def _usage(message: str) -> None:
    _say(message)
    raise typer.Exit(EXIT_USAGE)


def main() -> None:
    """Console entry point: run the app, turning any internal error into exit 3."""
    try:
        app()
    except SystemExit:
        raise
    except KeyboardInterrupt:
        typer.echo("rtaa: interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)
    except OSError as err:  # the environment's, not rtaa's: a full disk, a read-only place
        if os.environ.get("RTAA_DEBUG"):
            raise
        typer.echo(f"rtaa: error: {environment_message(err)}", err=True)
        sys.exit(EXIT_USAGE)
    except Exception as err:  # a bug: report it without a traceback wall
        if os.environ.get("RTAA_DEBUG"):
            raise
        detail = " ".join(str(err).split())  # one line, whatever the message holds
        typer.echo(
            f"rtaa: internal error: {type(err).__name__}: {detail} (a bug in rtaa; "
            "RTAA_DEBUG=1 shows the traceback)",
            err=True,
        )
        sys.exit(EXIT_INTERNAL)


if __name__ == "__main__":
    main()
