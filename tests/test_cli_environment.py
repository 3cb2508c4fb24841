"""A hostile environment, through the real `rtaa` process: special files, full
disks, unwritable places, signals. Every case is one line on stderr and an
exit code, never "a bug in rtaa" (exit 3)."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest
from shared import ROOT

pytestmark = [pytest.mark.sim, pytest.mark.compile]

SPEC = ROOT / "specs" / "adjacent_early.mission"
RTAA = [sys.executable, "-c", "from rtaa.cli import main; main()"]


def rtaa(*args: str, stdin: bytes | None = None, env: dict[str, str] | None = None,
         timeout: float = 60) -> subprocess.CompletedProcess[str]:
    """Run rtaa as a process; a hang fails the test through the timeout."""
    environment = {**os.environ, **(env or {})}
    environment.pop("RTAA_DEBUG", None)
    return subprocess.run(
        [*RTAA, *args], input=None if stdin is None else stdin.decode(), capture_output=True,
        text=True, timeout=timeout, env=environment, cwd=ROOT,
    )


def _one_line_error(result: subprocess.CompletedProcess[str]) -> str:
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "bug in rtaa" not in lines[0] and "Traceback" not in result.stderr
    return lines[0]


# --- special files ---------------------------------------------------------------


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_an_endless_device_is_refused_after_the_byte_limit(device: str) -> None:
    result = rtaa("check", device, timeout=30)
    assert result.returncode == 2
    assert "larger than the limit" in result.stdout


def test_a_fifo_without_a_writer_does_not_block(tmp_path: Path) -> None:
    fifo = tmp_path / "spec.mission"
    os.mkfifo(fifo)
    result = rtaa("check", str(fifo), timeout=30)
    assert result.returncode == 2
    assert "E-IO" in result.stdout


def test_a_fifo_with_a_writer_is_read(tmp_path: Path) -> None:
    fifo = tmp_path / "spec.mission"
    os.mkfifo(fifo)
    process = subprocess.Popen([*RTAA, "check", str(fifo)], stdout=subprocess.PIPE, text=True,
                               cwd=ROOT)
    with open(fifo, "w") as writer:
        writer.write(SPEC.read_text())
    out, _ = process.communicate(timeout=30)
    assert process.returncode == 0, out


def test_a_directory_is_an_io_error(tmp_path: Path) -> None:
    result = rtaa("check", str(tmp_path), timeout=30)
    assert result.returncode == 2
    assert "is a directory" in result.stdout


def test_check_dash_reads_standard_input() -> None:
    result = rtaa("check", "-", stdin=SPEC.read_bytes())
    assert result.returncode == 0, result.stdout
    assert "-: ok" in result.stdout


def test_version() -> None:
    result = rtaa("--version")
    assert result.returncode == 0
    assert result.stdout.startswith("rtaa ")


# --- outputs -------------------------------------------------------------------------


@pytest.mark.slow  # starts an episode: highway-env's import alone takes seconds
def test_seed_out_of_range_is_a_usage_error() -> None:
    for seed in ("-1", str(2**32)):
        result = rtaa("run", str(SPEC), "--seed", seed, "--steps", "1", "-q")
        assert result.returncode == 2
        assert "seed must lie in 0 .. 4294967295" in _one_line_error(result)


@pytest.mark.slow  # starts an episode: highway-env's import alone takes seconds
@pytest.mark.parametrize("target", ["/dev/full", "/proc/version"])
def test_a_trace_that_cannot_be_written_is_one_line_and_exit_2(target: str) -> None:
    if not os.path.exists(target):
        pytest.skip(f"{target} does not exist here")
    result = rtaa("run", str(SPEC), "--steps", "2", "--trace", target, "-q")
    assert result.returncode == 2
    assert target in _one_line_error(result)


@pytest.mark.slow  # starts an episode: highway-env's import alone takes seconds
def test_video_into_a_missing_directory_fails_before_the_episode(tmp_path: Path) -> None:
    trace = tmp_path / "trace.jsonl"
    video = tmp_path / "missing" / "run.gif"
    result = rtaa("run", str(SPEC), "--steps", "2", "--trace", str(trace), "--video", str(video))
    assert result.returncode == 2
    assert "does not exist" in _one_line_error(result)
    assert not trace.exists()  # nothing ran


def test_graph_into_an_unwritable_place_is_exit_2(tmp_path: Path) -> None:
    result = rtaa("graph", str(SPEC), "-o", str(tmp_path / "missing" / "g.dot"))
    assert result.returncode == 2
    assert "cannot write" in _one_line_error(result)


def _unformatted(tmp_path: Path) -> Path:
    path = tmp_path / "spec.mission"
    path.write_text(SPEC.read_text().replace("    road {", "  road {", 1))
    return path


def test_fmt_keeps_the_file_mode(tmp_path: Path) -> None:
    path = _unformatted(tmp_path)
    path.chmod(0o644)
    assert rtaa("fmt", str(path)).returncode == 0
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_fmt_writes_through_a_symlink(tmp_path: Path) -> None:
    target = _unformatted(tmp_path)
    link = tmp_path / "link.mission"
    link.symlink_to(target)
    before = target.read_text()
    assert rtaa("fmt", str(link)).returncode == 0
    assert link.is_symlink()
    assert target.read_text() != before


def test_fmt_refuses_a_read_only_file(tmp_path: Path) -> None:
    path = _unformatted(tmp_path)
    before = path.read_text()
    path.chmod(0o444)
    result = rtaa("fmt", str(path))
    assert result.returncode == 2
    assert "read-only" in _one_line_error(result)
    assert path.read_text() == before


def test_graph_keeps_the_mode_of_an_existing_output(tmp_path: Path) -> None:
    out = tmp_path / "g.dot"
    out.write_text("old")
    out.chmod(0o640)
    assert rtaa("graph", str(SPEC), "-o", str(out)).returncode == 0
    assert stat.S_IMODE(out.stat().st_mode) == 0o640
    assert out.read_text().startswith("digraph")


@pytest.mark.slow  # starts an episode: highway-env's import alone takes seconds
def test_a_missing_compiler_is_one_line_and_exit_2(tmp_path: Path) -> None:
    env = {"CC": str(tmp_path / "no-cc"), "RTAA_CACHE": ""}
    result = rtaa("run", str(SPEC), "--steps", "1", "--monitor", "rtaa", "-q", env=env)
    assert result.returncode == 2
    assert "no C compiler" in _one_line_error(result)


def test_an_internal_error_is_one_line(monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    from rtaa import cli

    def broken() -> None:
        raise RuntimeError("first line\nsecond line")

    monkeypatch.setattr(cli, "app", broken)
    monkeypatch.delenv("RTAA_DEBUG", raising=False)
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    assert exit_.value.code == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "first line second line" in err[0]


@pytest.mark.slow  # starts an episode: highway-env's import alone takes seconds
def test_ctrl_c_reports_the_complete_decisions_in_the_trace(tmp_path: Path) -> None:
    trace = tmp_path / "trace.jsonl"
    process = subprocess.Popen(
        [*RTAA, "run", str(SPEC), "--steps", "1000", "--trace", str(trace), "-q"],
        stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )
    def decisions() -> list[str]:  # the trace's lines after its header
        lines = trace.read_text().splitlines() if trace.exists() else []
        return [line for line in lines if "rtaa_trace" not in json.loads(line)]

    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not decisions():  # the episode has begun
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    held = len(decisions())
    assert held and err.strip() == f"rtaa: interrupted; the trace holds {held} complete decisions"


def test_graph_refuses_a_read_only_output_and_writes_through_a_symlink(tmp_path: Path) -> None:
    locked = tmp_path / "locked.dot"
    locked.write_text("old")
    locked.chmod(0o444)
    result = rtaa("graph", str(SPEC), "-o", str(locked))
    assert result.returncode == 2 and "read-only" in _one_line_error(result)
    assert locked.read_text() == "old"
    target, link = tmp_path / "target.dot", tmp_path / "link.dot"
    target.write_text("old")
    link.symlink_to(target)
    assert rtaa("graph", str(SPEC), "-o", str(link)).returncode == 0
    assert link.is_symlink() and target.read_text().startswith("digraph")
