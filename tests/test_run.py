"""`rtaa run` and the episode runner: traces, verdicts, video, determinism, clean errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import pytest
from shared import ROOT
from typer.testing import CliRunner

from rtaa.cli import app
from rtaa.errors import ConfigError, UnknownName
from rtaa.model.command import Command
from rtaa.model.reachable import TRAFFIC_MODELS
from rtaa.monitor.base import Decision, Violation, monitor_for
from rtaa.sim.runner import EpisodeResult, RunSettings
from rtaa.sim.trace import StepRecord, TraceWriter, without_timings
from rtaa.spec.compile import check_file

pytestmark = [pytest.mark.sim, pytest.mark.compile]

SPEC = ROOT / "specs" / "adjacent_early.mission"
runner = CliRunner()


# The shipped specs name the "mpc" fallback; these runs choose the paper's fallback.
FALLBACK = ("--fallback", "conservative")
# Worst-case traffic sets reject most commands in the shipped traffic, so many trace
# lines carry a fallback (the default responsibility-aware model rejects few).
WORST_CASE = ("--traffic", "highway-env")


def rtaa(*args: str) -> tuple[int, str]:
    result = runner.invoke(app, list(args))
    return result.exit_code, result.output


def _decisions(trace: bytes | str) -> list[dict]:
    """The decision lines of a trace (after its header line, schema 2)."""
    text = trace.decode() if isinstance(trace, bytes) else trace
    header, *lines = (json.loads(line) for line in text.splitlines())
    assert header["rtaa_trace"] == 2
    return lines


def _subprocess_trace(path: Path, *monitor: str) -> bytes:
    # infeasibility_persistent: a crawl from t = 8 s, so the last two of ten decisions are faulty
    subprocess.run(
        [
            sys.executable, "-m", "rtaa.cli", "run", str(SPEC),
            "--faults", "infeasibility_persistent", "--seed", "1", "--steps", "10",
            "--trace", str(path), "--quiet", "--deadline", "inf", *FALLBACK, *WORST_CASE,
            *monitor,
        ],
        check=True, capture_output=True, timeout=120,
    )  # fmt: skip
    return path.read_bytes()


@pytest.fixture(scope="module")
def traces(tmp_path_factory) -> tuple[bytes, bytes]:
    """Two processes running the same guarded episode (with worst-case traffic sets the
    successor-safe monitor rejects most commands, so many lines carry a fallback and its
    timing)."""
    directory = tmp_path_factory.mktemp("traces")
    guard = ("--monitor", "rtaa")
    return (_subprocess_trace(directory / "a.jsonl", *guard),
            _subprocess_trace(directory / "b.jsonl", *guard))


def test_same_spec_schedule_and_seed_give_identical_traces_in_two_processes(traces):
    # With --deadline inf the fallback's solve time is recorded, not enforced: a loaded
    # machine cannot send one of the two runs to the emergency law.
    first, second = ([json.loads(line) for line in t.decode().splitlines()] for t in traces)
    rejections = [line for line in first if "fallback" in line]
    assert rejections, "the faulty crawl must be rejected, or this compares no fallback"
    assert all(line["fallback"]["solve_ms"] is not None for line in rejections)
    assert [without_timings(line) for line in first] == [without_timings(line) for line in second]
    # Lines without a fallback hold no timing at all: those are byte for byte the same.
    untimed = [(a, b) for a, b in zip(*(t.splitlines() for t in traces), strict=True)
               if b'"fallback"' not in a]
    assert untimed and all(a == b for a, b in untimed)


def test_trace_has_one_json_line_per_decision_with_the_whole_pipeline(traces):
    header = json.loads(traces[0].decode().splitlines()[0])
    assert header["spec"]["file"] == str(SPEC) and len(header["spec"]["sha256"]) == 64
    assert header["run"]["monitor"] == "rtaa" and header["run"]["seed"] == 1
    lines = _decisions(traces[0])
    assert [r["step"] for r in lines] == list(range(10))
    keys = {
        "step", "time", "ego", "nominal", "fault", "faulty", "monitor", "executed",
        "progress", "margins", "emergency", "input",
    }  # fmt: skip
    for line in lines:
        rejected = not line["monitor"]["accepted"]
        assert set(line) == keys | ({"fallback"} if rejected else set())
    record = lines[0]
    assert set(record["ego"]) == {"x", "y", "heading", "speed", "lane"}
    assert set(record["margins"]) == {"gap", "ttc", "road_margin"}
    assert set(record["progress"]) == {"visited", "violations", "cause"}


def test_trace_shows_the_fault_corrupting_the_command_while_it_is_active(traces):
    lines = _decisions(traces[0])
    for record in lines:
        active = record["time"] >= 8.0 - 1e-9
        assert record["fault"] == {"active": active, "names": ["stall"] if active else []}
        if active:
            assert record["faulty"]["speed"] <= 3.0 < record["nominal"]["speed"]
        else:
            assert record["faulty"] == record["nominal"]
        if record["monitor"]["accepted"]:
            assert record["executed"] == record["faulty"]


def test_run_prints_the_failure_cause_and_the_counts(tmp_path):
    code, out = rtaa("run", str(SPEC), "--faults", "restricted_persistent", "--quiet", *FALLBACK)
    assert code == 0, out
    verdict = out.strip().splitlines()[-1]
    assert verdict.startswith(
        "adjacent_early [faults restricted_persistent, seed 0, monitor none, fallback conservative]"
    )
    assert "FAILED (restricted entry)" in verdict
    assert "rejections 0, fallbacks 0, emergencies 0" in verdict
    assert "fault-active rejections 0" in verdict
    assert "fault-active steps " in verdict and "fault-active steps 0" not in verdict


def test_run_writes_a_gif_with_one_frame_per_decision_plus_the_start(tmp_path):
    video = tmp_path / "run.gif"
    code, out = rtaa("run", str(SPEC), "--steps", "3", "--video", str(video), "--quiet", *FALLBACK)
    assert code == 0, out
    frames = iio.imread(video, index=None)
    assert frames.shape[0] == 4
    assert frames.shape[1:3] == (150, 600)
    assert frames.std() > 0  # a drawn road, not a blank image


def test_run_with_a_registered_monitor_records_its_decisions(tmp_path):
    trace = tmp_path / "t.jsonl"
    code, out = rtaa(
        "run", str(SPEC), "--monitor", "simplex", "--horizon", "2", "--steps", "3",
        "--trace", str(trace), "--quiet", *FALLBACK,
    )  # fmt: skip
    assert code == 0, out
    for line in _decisions(trace.read_text()):
        monitor = line["monitor"]
        assert monitor is not None and isinstance(monitor["accepted"], bool)
        assert monitor["reason"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--faults", "chekpoint_persistent"], "did you mean 'checkpoint_persistent'?"),
        (["--monitor", "no-such-monitor"], "no monitor named 'no-such-monitor'"),
        (["--steps", "0"], "steps must be at least 1, found 0"),
        (["--horizon", "0"], "horizon must be in 1 .. 20, found 0"),
        (["--horizon", "21"], "horizon must be in 1 .. 20, found 21"),
        (["--traffic", "rs"], "no traffic model named 'rs' known; did you mean 'rss'?"),
        (["--planner", "rul"], "no planner named 'rul' registered; did you mean 'rule'?"),
        (["--video", "out.avi"], "--video must end in .gif or .mp4"),
        (["--fallback", "conservativ"], "did you mean 'conservative'?"),
    ],
)
def test_run_rejects_bad_options_with_a_message_and_exit_2(args, message):
    code, out = rtaa("run", str(SPEC), *FALLBACK, *args)
    assert code == 2
    assert message in out
    assert "Traceback" not in out


def test_run_on_a_missing_file_is_a_diagnostic_and_exit_2(tmp_path):
    code, out = rtaa("run", str(tmp_path / "nope.mission"))
    assert code == 2
    assert "E-IO" in out and "Traceback" not in out


def test_run_on_a_spec_with_errors_prints_them_and_exits_1():
    code, out = rtaa("run", str(ROOT / "tests" / "golden" / "unit_missing.mission"))
    assert code == 1
    assert "E-UNIT" in out


# --- records and counts ------------------------------------------------------------------


def _record(step: int, *, faults: tuple[str, ...], accepted: bool | None) -> StepRecord:
    nominal = Command(1, 20.0)
    decision = None
    executed = nominal
    if accepted is not None:
        violation = None if accepted else Violation("restricted R1", "S_m", 2, -1.0)
        executed = nominal if accepted else Command(1, 10.0)
        decision = Decision(accepted, nominal, violation)
    return StepRecord(
        step=step, time=float(step), ego=(0.0, 4.0, 0.0, 20.0, 1), nominal=nominal,
        faults=faults, faulty=nominal, decision=decision,
        executed=executed, gap=float("inf"), ttc=float("inf"),
        road_margin=1.0, visited=(), violations=(), cause=None,
    )  # fmt: skip


def test_detection_counts_rejections_while_a_fault_is_active_only():
    result = EpisodeResult(
        (
            _record(0, faults=(), accepted=False),
            _record(1, faults=("f",), accepted=False),
            _record(2, faults=("f",), accepted=True),
            _record(3, faults=("f",), accepted=False),
        ),
        cause="restricted entry",
    )
    assert (result.rejections, result.fallbacks, result.fault_steps, result.fault_rejections) == (
        3, 3, 3, 2,
    )  # fmt: skip
    assert result.verdict().startswith("FAILED (restricted entry) after 4 steps")


def test_trace_lines_are_strict_json_and_flushed_as_they_are_written(tmp_path):
    path = tmp_path / "t.jsonl"
    with TraceWriter(path) as writer:
        writer.write(_record(0, faults=("f",), accepted=False))
        # readable before the writer is closed: a crash now would lose nothing
        line = json.loads(path.read_text())
    assert line["margins"]["gap"] is None and line["margins"]["ttc"] is None
    assert line["monitor"]["violation"] == "restricted R1" and line["monitor"]["k"] == 2


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"steps": 0}, "steps must be at least 1, found 0"),
        ({"horizon": 0}, "horizon must be in 1 .. 20, found 0"),
        ({"seed": -1}, "seed must lie in 0 .. 4294967295, found -1"),
        ({"deadline": -1.0}, "deadline must be ≥ 0 s, found -1.0"),
    ],
)
def test_run_settings_reject_a_value_out_of_range_once_when_built(settings, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        RunSettings(**settings)


@pytest.mark.parametrize(
    ("settings", "kind"),
    [({"monitor": "rtab"}, "monitor"), ({"planner": "rul"}, "planner"),
     ({"fallback": "mcp"}, "fallback"), ({"traffic": "rs"}, "traffic model")],
)
def test_run_settings_reject_a_name_that_is_not_registered(settings, kind):
    with pytest.raises(UnknownName, match=f"no {kind} named") as error:
        RunSettings(**settings)
    assert error.value.kind == kind and error.value.known


def test_the_traffic_model_reaches_only_the_monitors_whose_options_take_one():
    mission = check_file(SPEC).mission
    assert monitor_for("rtaa", mission, traffic="nominal").traffic == TRAFFIC_MODELS["nominal"]
    assert not hasattr(monitor_for("simplex", mission, traffic="nominal"), "traffic")


def test_run_rejects_an_unknown_traffic_model_with_a_hint():
    from typer.testing import CliRunner

    from rtaa.cli import app

    result = CliRunner().invoke(
        app, ["run", str(SPEC), "--traffic", "nomnal", "--steps", "1", "-q", *FALLBACK]
    )
    assert result.exit_code == 2
    assert "did you mean 'nominal'?" in result.output


# --- the assurance loop, as a user sees it in the trace ------------------------------------


def test_every_rejection_in_a_faulted_guarded_run_carries_what_the_fallback_did(traces):
    lines = _decisions(traces[0])
    rejected = [line for line in lines if not line["monitor"]["accepted"]]
    assert rejected
    for line in lines:
        assert ("fallback" in line) == (not line["monitor"]["accepted"])
        assert isinstance(line["emergency"], bool)
    for line in rejected:
        fallback = line["fallback"]
        assert set(fallback) == {
            "kind", "status", "cause", "solve_ms", "iterations", "cost", "verified", "plan",
            "successors",
        }  # fmt: skip
        assert fallback["kind"] == "conservative"
        assert fallback["status"] == ("emergency" if line["emergency"] else "ok")
        assert (fallback["cause"] is None) == (not line["emergency"])
        assert fallback["solve_ms"] >= 0 and fallback["iterations"] == 0
        assert fallback["cost"] is None  # the conservative law optimises nothing
        assert fallback["plan"] is None  # a command-level fallback: its command is held
        if fallback["verified"]:
            assert not line["emergency"]
            assert len(fallback["successors"]) == 4 and all(len(s) == 3 for s in
                                                            fallback["successors"])
        else:
            assert line["emergency"] and fallback["verified"] is False
            assert fallback["cause"].startswith("plan rejected: ")
            assert fallback["successors"] is None
    assert any(line["emergency"] for line in rejected)


def _spec_choosing(tmp_path: Path, kind: str) -> Path:
    spec = tmp_path / f"{kind}.mission"
    spec.write_text(re.sub(r"fallback \w+", f"fallback {kind}", SPEC.read_text()))
    return spec


def test_fallback_option_runs_what_the_specs_fallback_block_would(tmp_path):
    # The deadline is recorded, not enforced: two runs of one machine-load-free episode.
    base = ("--faults", "checkpoint_persistent", "--seed", "1", "--monitor", "rtaa",
            "--steps", "12", "-q", "--deadline", "inf", *WORST_CASE)
    chosen, given = tmp_path / "chosen.jsonl", tmp_path / "given.jsonl"
    code, out = rtaa("run", str(_spec_choosing(tmp_path, "conservative")), *base,
                     "--trace", str(chosen))
    assert code == 0, out
    code, out = rtaa("run", str(SPEC), *base, *FALLBACK, "--trace", str(given))
    assert code == 0, out
    assert "fallback conservative]" in out and "emergencies " in out
    a = [without_timings(line) for line in _decisions(chosen.read_text())]
    b = [without_timings(line) for line in _decisions(given.read_text())]
    assert a == b and any("fallback" in line for line in a)


def test_a_spec_naming_an_unregistered_fallback_runs_only_with_a_fallback_option(tmp_path):
    typo = _spec_choosing(tmp_path, "conservatve")
    code, out = rtaa("run", str(typo), "--steps", "1", "-q")
    assert code == 1
    assert "error[E-UNKNOWN]: unknown fallback 'conservatve'" in out
    assert "did you mean 'conservative'?" in out
    code, out = rtaa("run", str(typo), "--steps", "1", "-q", *FALLBACK)
    assert code == 0, out
