"""`rtaa bench`: the grid, executors giving the same records, kill and resume, bad input.

The campaigns here run a small world (tests/data/short.mission: a 600 m road, six
vehicles) in the real simulator with the real monitors; the full campaign is a
bench (``rtaa bench``), not a test.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rtaa.bench.campaign import ROLLOUTS, run_campaign, without_timing
from rtaa.bench.executors import SerialExecutor, make_executor
from rtaa.bench.grid import Campaign, RolloutKey, SpecSource, load_campaign
from rtaa.bench.methods import METHODS
from rtaa.bench.records import load_records
from rtaa.bench.report import build_report
from rtaa.bench.rollout import RolloutJob, run_rollout
from rtaa.cli import app
from rtaa.errors import CampaignError

pytestmark = [pytest.mark.sim, pytest.mark.compile]

SHORT = str(Path(__file__).parent / "data" / "short.mission")
SMALL = Campaign(specs=(SHORT,), seeds=(0, 1), methods=("none", "simplex", "rtaa"),
                 densities=("nominal",), horizons=())
SMALL_ARGS = ["--specs", SHORT, "--seeds", "0-1", "--methods", "none,simplex,rtaa",
              "--densities", "nominal", "--horizons", "none"]


TIMED = {"Runtime/step (ms)", "Cost (ms/step)"}
"""Table columns of wall-clock times: the only cells two runs of a grid differ in."""


def _lines(records: list[dict]) -> list[str]:
    return sorted(json.dumps(without_timing(r), sort_keys=True) for r in records)


def _tables(records: list[dict], out: Path) -> dict[str, list]:
    """The report's tables, minus the timing table and the timed columns."""
    report = build_report(records, out)
    return {name: [(c.name, table.column(c.name)) for c in table.columns if c.name not in TIMED]
            for name, table in report.tables.items() if name != "timing"}


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small grid, run serially in this process (the reference)."""
    out = tmp_path_factory.mktemp("serial")
    run_campaign(SMALL, out, SerialExecutor())
    return out


def test_the_default_grid_is_the_papers_108_faulted_rollouts_per_method() -> None:
    keys = Campaign().rollouts()
    baseline = Counter(k.method for k in keys if k.schedule is not None and k.horizon is None)
    assert baseline == dict.fromkeys(METHODS, 108)
    ablation = Counter(k.horizon for k in keys if k.schedule is not None and k.horizon)
    assert ablation == {1: 108, 2: 108, 6: 108, 8: 108}  # H = 4 is the baseline's own run
    fault_free = Counter(k.horizon for k in keys if k.schedule is None)
    assert fault_free == {1: 18, 2: 18, None: 18, 6: 18, 8: 18}
    assert {k.method for k in keys if k.horizon or k.schedule is None} == {"rtaa"}
    assert len({k.id for k in keys}) == len(keys)


def test_a_campaign_file_sets_the_axes_and_the_command_line_overrides_it(tmp_path: Path) -> None:
    spec = tmp_path / "short.mission"
    spec.write_text(Path(SHORT).read_text())
    path = tmp_path / "c.toml"
    path.write_text('specs = ["short.mission"]\nseeds = [3, 4]\nmethods = ["none"]\n'
                    'densities = ["dense"]\nhorizons = []\n')
    campaign = load_campaign(path, seeds=(7,))
    assert campaign.seeds == (7,) and campaign.densities == ("dense",)
    keys = campaign.rollouts()
    assert {(k.method, k.seed, k.density) for k in keys} == {("none", 7, "dense")}
    assert {k.schedule for k in keys} == {"restricted_persistent", "checkpoint_partial"}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('methods = ["none", "rtaaa"]', "unknown method 'rtaaa'"),
        ('densities = ["thick"]', "unknown density 'thick'"),
        ('colour = "red"', "unknown campaign setting(s) colour"),
        ("seeds = [", "c.toml"),
        ('traffic = "psychic"', "unknown traffic model 'psychic'"),
    ],
)
def test_a_bad_campaign_file_is_an_error_that_says_what(tmp_path: Path, text: str,
                                                         message: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(text + "\n")
    with pytest.raises(CampaignError) as error:
        load_campaign(path).rollouts()
    assert message in str(error.value)


def test_a_spec_with_errors_is_reported_as_rtaa_check_reports_it(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mission"
    bad.write_text("mission m { road { lanes 0 } }\n")
    with pytest.raises(CampaignError, match=r"bad\.mission:1:"):
        Campaign(specs=(str(bad),), horizons=()).rollouts()


def test_a_rollout_that_raises_is_recorded_with_its_error() -> None:
    source = SpecSource(SHORT, Path(SHORT).read_text())
    key = RolloutKey("rtaa", SHORT, "no_such_schedule", "nominal", 0, None)
    record = run_rollout(RolloutJob(key, source, "rss", (0.0, 0.0)))
    assert "no_such_schedule" in record["error"] and record["id"] == key.id


def test_records_are_the_same_serially_and_in_a_process_pool(serial: Path, tmp_path: Path) -> None:
    pool = make_executor("process", 2)
    with pool:
        run_campaign(SMALL, tmp_path, pool, window=4)
    reference = load_records(serial / ROLLOUTS)
    assert len(reference) == len(SMALL.rollouts()) == 12
    assert _lines(load_records(tmp_path / ROLLOUTS)) == _lines(reference)
    assert all(r["error"] is None for r in reference)


def test_simplex_never_detects_and_the_labels_are_only_the_needed_ones(serial: Path) -> None:
    records = load_records(serial / ROLLOUTS)
    assert all(not r["detection"]["detected"] for r in records if r["method"] != "rtaa")
    for r in records:  # labels only faulty commands, at most one per fault-active step
        assert r["labels"] <= r["fault_steps"]


def _wait_for_records(process: subprocess.Popen[bytes], path: Path, lines: int) -> None:
    """Wait (at most 120 s) until the running campaign has written `lines` records to `path`,
    or has ended."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        if path.exists() and path.read_bytes().count(b"\n") >= lines:
            return
        time.sleep(0.05)


def test_a_killed_campaign_resumes_with_every_rollout_once(serial: Path, tmp_path: Path) -> None:
    command = [sys.executable, "-m", "rtaa.cli", "bench", *SMALL_ARGS, "--executor", "serial",
               "-q", "--out", str(tmp_path)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    path = tmp_path / ROLLOUTS
    _wait_for_records(process, path, 3)
    assert process.poll() is None, "the campaign ended before it could be killed"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    done = len(load_records(path))
    assert 3 <= done < 12
    with path.open("ab") as file:  # as if the kill had torn a line
        file.write(b'{"id": "torn')
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert f"{12 - done} run now, {done} resumed" in result.stdout
    records = load_records(path)
    assert Counter(r["id"] for r in records) == dict.fromkeys((k.id for k in SMALL.rollouts()), 1)
    reference = load_records(serial / ROLLOUTS)
    assert _lines(records) == _lines(reference)
    assert _tables(records, tmp_path / "a") == _tables(reference, tmp_path / "b")
    assert (tmp_path / "baseline.md").exists() and (tmp_path / "baseline.png").exists()


@pytest.mark.sim
def test_a_terminated_campaign_stops_its_workers_and_says_how_to_resume(tmp_path: Path) -> None:
    command = [sys.executable, "-m", "rtaa.cli", "bench", *SMALL_ARGS, "--executor", "process",
               "-j", "2", "-q", "--out", str(tmp_path)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    _wait_for_records(process, tmp_path / ROLLOUTS, 2)
    assert process.poll() is None, "the campaign ended before it could be terminated"
    workers = [int(p) for p in subprocess.run(["pgrep", "-P", str(process.pid)],
                                              capture_output=True, text=True).stdout.split()]
    assert workers, "the process executor started no worker"
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and b"rerun the same command to continue" in stderr
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and any(Path(f"/proc/{w}").exists() for w in workers):
        time.sleep(0.1)
    assert not any(Path(f"/proc/{w}").exists() for w in workers), "a worker outlived the run"


def test_a_results_directory_of_other_settings_is_refused(serial: Path, tmp_path: Path) -> None:
    (tmp_path / "campaign.json").write_text((serial / "campaign.json").read_text())
    other = Campaign(specs=SMALL.specs, seeds=(0,), methods=("none",), densities=("nominal",),
                     horizons=(), traffic="nominal")
    with pytest.raises(CampaignError, match="traffic 'rss', not 'nominal'"):
        run_campaign(other, tmp_path, SerialExecutor())


def test_a_results_directory_names_specs_by_file_name_and_resumes_on_another_path(
        serial: Path, tmp_path: Path) -> None:
    # Where a spec was read is the machine's: the records, campaign.json and a resume
    # elsewhere know the spec by its file name and its text.
    settings = json.loads((serial / "campaign.json").read_text())
    assert settings["specs"].keys() == {"short.mission"}
    assert settings["grid"]["specs"] == ["short.mission"]
    assert {r["spec"] for r in load_records(serial / ROLLOUTS)} == {"short.mission"}
    moved = tmp_path / "elsewhere" / "short.mission"
    moved.parent.mkdir()
    moved.write_text(Path(SHORT).read_text())
    out = tmp_path / "out"
    out.mkdir()
    for name in ("campaign.json", ROLLOUTS):
        (out / name).write_text((serial / name).read_text())
    run = run_campaign(dataclasses.replace(SMALL, specs=(str(moved),)), out, SerialExecutor())
    assert run.ran == 0
    moved.write_text(Path(SHORT).read_text() + "\n# edited\n")
    with pytest.raises(CampaignError, match=r"another version of short\.mission"):
        run_campaign(dataclasses.replace(SMALL, specs=(str(moved),)), out, SerialExecutor())


def test_a_directory_that_keyed_specs_by_path_still_refuses_another_version(
        serial: Path, tmp_path: Path) -> None:
    settings = json.loads((serial / "campaign.json").read_text())
    settings["specs"] = {f"/elsewhere/{n}": d for n, d in settings["specs"].items()}
    (tmp_path / "campaign.json").write_text(json.dumps(settings))
    edited = tmp_path / "short.mission"
    edited.write_text(Path(SHORT).read_text() + "\n# edited\n")
    with pytest.raises(CampaignError, match=r"another version of short\.mission"):
        run_campaign(dataclasses.replace(SMALL, specs=(str(edited),)), tmp_path, SerialExecutor())


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--methods", "none,bogus"], "unknown method 'bogus'"),
        (["--seeds", "a-b"], "--seeds takes integers"),
        (["--executor", "cloud"], "no executor named 'cloud' known (serial, process, ray)"),
        (["--jobs", "0"], "--jobs must be at least 1"),
        (["--specs", "missing.mission"], "cannot read missing.mission"),
    ],
)
def test_bad_options_exit_2_with_a_message(args: list[str], message: str) -> None:
    result = CliRunner().invoke(app, ["bench", *args, "-q"])
    assert result.exit_code == 2, result.output
    assert message in result.output


def test_report_of_a_directory_without_results_exits_2(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["bench", "report", str(tmp_path)])
    assert result.exit_code == 2 and "not found" in result.output


@pytest.mark.ray
def test_records_are_the_same_on_a_local_ray_cluster(serial: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="Ray not installed (pip install 'rtaa[ray]')")
    pool = make_executor("ray", 2)
    try:
        run_campaign(SMALL, tmp_path, pool, window=4)
    finally:
        pool.shutdown()
    assert _lines(load_records(tmp_path / ROLLOUTS)) == _lines(load_records(serial / ROLLOUTS))


def test_the_planner_axis_names_its_rollouts_and_refuses_an_unknown_planner() -> None:
    keys = dataclasses.replace(SMALL, planners=("rule",)).rollouts()
    assert all(not k.id.startswith("planner=") for k in keys)
    with pytest.raises(CampaignError, match="unknown planner 'oracle'"):
        dataclasses.replace(SMALL, planners=("oracle",))
    key = dataclasses.replace(keys[0], planner="dqn")
    assert key.id == f"planner=dqn/{keys[0].id}"
