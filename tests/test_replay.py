"""`rtaa replay`: a faulted run's trace judged again, exactly with the recorded settings,
and as a run with another H decides at the same states; clean errors for bad traces."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
from shared import ROOT
from typer.testing import CliRunner

from rtaa.cli import app
from rtaa.model.command import Command
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.replay import replay
from rtaa.sim.trace import decode_input, encode_input
from rtaa.spec.automaton import MissionState

pytestmark = [pytest.mark.sim, pytest.mark.compile]

SPEC = ROOT / "tests" / "data" / "short.mission"
RUN = ("--faults", "checkpoint_partial", "--monitor", "rtaa", "--fallback", "conservative",
       "--steps", "12", "-q")  # fmt: skip
runner = CliRunner()


def _record(path: Path, *extra: str) -> list[dict]:
    result = runner.invoke(app, ["run", str(SPEC), *RUN, "--trace", str(path), *extra])
    assert result.exit_code == 0, result.output
    return [json.loads(line) for line in path.read_text().splitlines()[1:]]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, list[dict], list[dict]]:
    """A faulted run at the spec's H = 4 and the same run at H = 1: the H = 4 run rejects
    a command at step 5 for a violation at k = 2, which H = 1 does not see."""
    directory = tmp_path_factory.mktemp("replay")
    h4 = _record(directory / "h4.jsonl")
    h1 = _record(directory / "h1.jsonl", "--horizon", "1")
    return directory / "h4.jsonl", h4, h1


def test_replay_with_the_recorded_settings_reproduces_every_decision(recorded):
    path, lines, _ = recorded
    result = replay(path)
    assert result.changes == ()
    assert list(result.decisions_after) == [line["monitor"] for line in lines]
    assert result.rejections_before == result.rejections_after > 0


def test_replay_with_another_horizon_decides_as_a_run_with_it_at_the_same_states(recorded):
    path, h4, h1 = recorded
    result = replay(path, horizon=1)
    assert result.changes, "H = 1 must change some decision of the H = 4 run, or this tests nothing"
    compared = 0
    for old, new, replayed in zip(h4, h1, result.decisions_after, strict=False):
        if old["input"] != new["input"]:
            break  # the runs reached different states: replay says nothing about the H = 1 run
        assert replayed == new["monitor"]
        compared += 1
    changed = {c.step for c in result.changes}
    assert any(step < compared for step in changed), (compared, changed)


def test_replay_prints_the_changes_and_the_rejection_counts(recorded):
    path, _, _ = recorded
    out = runner.invoke(app, ["replay", str(path), "--horizon", "1"])
    assert out.exit_code == 0, out.output
    assert "recorded with monitor rtaa, H 4, traffic default" in out.stdout
    assert "replayed with monitor rtaa, H 1, traffic default" in out.stdout
    assert "-> accepted" in out.stdout and "rejections: " in out.stdout


def test_input_round_trips_exactly_with_non_finite_numbers():
    rows = [(10.0, 4.0, 20.1, 20.1, 0.01, 1), (0.1 + 0.2, 8.0, 0, 0, 0, 2)]
    z = MissionState((0, 2), (math.inf, 1e-300))
    inp = MonitorInput(1 / 3, 0.0123, 5.5, 4.0, -0.0, 21.0, 1, 0, math.inf,
                       OtherVehicles.from_rows(rows), frozenset({"A"}), False, z)  # fmt: skip
    text = json.dumps(encode_input(inp, Command(0, math.nan)), allow_nan=False)
    back, u = decode_input(json.loads(text))
    assert back.mission_state == inp.mission_state and back.visited == inp.visited
    assert (back.time, back.target_speed, back.x) == (inp.time, inp.target_speed, inp.x)
    assert back.others.table.tolist() == inp.others.table.tolist()
    assert back.others.lane.tolist() == [1, 2] and math.isnan(u.target_speed)


@pytest.mark.parametrize(
    ("content", "message", "code"),
    [
        ('{"step": 0}\n', "not an rtaa trace of schema 2", 1),
        ("", "the trace is empty", 1),
        ('{"rtaa_trace": 2}\n{"step": 0, "time"', ":2:", 1),
    ],
)
def test_a_bad_trace_is_named_with_its_line_and_no_traceback(tmp_path, content, message, code):
    path = tmp_path / "t.jsonl"
    path.write_text(content)
    result = runner.invoke(app, ["replay", str(path)])
    assert result.exit_code == code
    assert message in result.stderr and "Traceback" not in result.stderr


def test_a_missing_trace_exits_2_and_a_bad_option_exits_2(recorded):
    assert runner.invoke(app, ["replay", "/nonexistent.jsonl"]).exit_code == 2
    result = runner.invoke(app, ["replay", str(recorded[0]), "--monitor", "rtab"])
    assert result.exit_code == 2 and "did you mean 'rtaa'?" in result.stderr


def test_a_changed_spec_is_refused_unless_the_recorded_one_is_given(recorded, tmp_path):
    trace = tmp_path / "t.jsonl"
    header, *lines = recorded[0].read_text().splitlines()
    edited = tmp_path / "short.mission"
    edited.write_text(SPEC.read_text().replace("vehicles 6", "vehicles 7"))
    moved = json.loads(header)
    moved["spec"]["file"] = str(edited)
    trace.write_text("\n".join([json.dumps(moved), *lines]) + "\n")
    result = runner.invoke(app, ["replay", str(trace)])
    assert result.exit_code == 1
    assert "is not the spec the trace was recorded with" in result.stderr
    assert "--spec" in result.stderr
    shutil.copy(SPEC, tmp_path / "recorded.mission")
    assert runner.invoke(app, ["replay", str(trace), "--spec", str(tmp_path / "recorded.mission")]
                         ).exit_code == 0  # fmt: skip
