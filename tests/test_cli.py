"""`rtaa check | fmt | graph` as a user sees them: output, exit codes, no tracebacks."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest
from shared import ROOT, SPEC_FILES
from typer.testing import CliRunner

from rtaa.cli import app
from rtaa.fallback import FALLBACKS
from rtaa.spec.compile import check_file
from rtaa.spec.parser import MAX_FILE_BYTES

GOLDEN = ROOT / "tests" / "golden"
runner = CliRunner()


def rtaa(*args: str) -> tuple[int, str]:
    result = runner.invoke(app, list(args))
    return result.exit_code, result.output


def _unregistered_fallbacks() -> list[tuple[str, str]]:
    """(file, kind) of each shipped spec whose fallback kind is not registered here
    (the shipped specs name "mpc", which lands on its own)."""
    out = []
    for path in SPEC_FILES:
        kind = check_file(path).mission.fallback.kind
        if kind not in FALLBACKS:
            out.append((str(path), kind))
    return out


def test_check_accepts_every_shipped_spec_except_a_fallback_that_is_not_registered():
    code, out = rtaa("check", "--format", "json", *map(str, SPEC_FILES))
    found = [(d["file"], d["code"], d["message"]) for d in json.loads(out)]
    expected = [(f, "E-UNKNOWN", f"unknown fallback '{k}'") for f, k in _unregistered_fallbacks()]
    assert found == expected
    assert code == (1 if expected else 0)


def test_check_accepts_a_shipped_spec_naming_a_registered_fallback(tmp_path):
    spec = tmp_path / "adjacent_early.mission"
    text = (ROOT / "specs" / "adjacent_early.mission").read_text()
    spec.write_text(re.sub(r"fallback \w+ \{[^}]*\}", "fallback conservative { }", text))
    code, out = rtaa("check", str(spec))
    assert code == 0, out
    assert "1 file(s): 0 error(s), 0 warning(s)" in out


def test_check_rejects_an_unregistered_fallback_with_line_column_and_hint(tmp_path):
    spec = tmp_path / "typo.mission"
    text = (ROOT / "specs" / "adjacent_early.mission").read_text()
    spec.write_text(re.sub(r"fallback \w+", "fallback conservatve", text))
    code, out = rtaa("check", "--format", "json", str(spec))
    assert code == 1
    [diag] = json.loads(out)
    line = next(i for i, s in enumerate(text.splitlines(), 1) if s.strip().startswith("fallback"))
    assert (diag["code"], diag["line"]) == ("E-UNKNOWN", line)
    assert diag["column"] == text.splitlines()[line - 1].index("fallback") + len("fallback ") + 1
    assert diag["hint"] == "did you mean 'conservative'?"


def test_check_summary_prints_verdict_and_automaton_size(tmp_path):
    spec = tmp_path / "adjacent_early.mission"
    text = (ROOT / "specs" / "adjacent_early.mission").read_text()
    spec.write_text(re.sub(r"fallback \w+", "fallback conservative", text))
    code, out = rtaa("check", "--summary", str(spec))
    assert code == 0, out
    assert "mission adjacent_early: feasible" in out
    assert "automaton:" in out and "locations" in out


def test_check_reports_error_with_caret_and_exits_1():
    code, out = rtaa("check", str(GOLDEN / "unit_missing.mission"))
    assert code == 1
    assert "unit_missing.mission:4:33: error[E-UNIT]: expected a length, found a bare number" in out
    assert "^^^" in out and "hint: write '200 m'" in out


def test_check_explains_an_infeasible_mission():
    code, out = rtaa("check", str(GOLDEN / "infeasible_deadline.mission"))
    assert code == 1
    assert "E-INFEASIBLE" in out and "checkpoint A needs" in out and "deadline is 6 s" in out


def test_check_json_has_one_object_per_diagnostic():
    code, out = rtaa("check", "--format", "json", str(GOLDEN / "unknown_setting.mission"))
    assert code == 1
    [diag] = json.loads(out)
    assert diag["code"] == "E-UNKNOWN" and diag["severity"] == "error"
    assert (diag["line"], diag["column"]) == (2, 35)
    assert diag["hint"] == "did you mean 'speed_limit'?"
    assert set(diag) == {"code", "severity", "file", "line", "column", "end", "message", "hint"}


def test_warnings_alone_exit_0():
    code, out = rtaa("check", str(GOLDEN / "warn_empty_schedule.mission"))
    assert code == 0, out
    assert "warning[W-UNUSED]" in out


@pytest.mark.parametrize("name", ["io_binary", "io_empty", "io_not_utf8"])
def test_unreadable_file_is_a_diagnostic_and_exit_2(name):
    code, out = rtaa("check", str(GOLDEN / f"{name}.mission"))
    assert code == 2
    assert "error[E-IO]" in out


def test_missing_file_and_directory_exit_2(tmp_path):
    assert rtaa("check", str(tmp_path / "nope.mission"))[0] == 2
    assert rtaa("check", str(tmp_path))[0] == 2


def test_huge_file_is_refused(tmp_path):
    big = tmp_path / "big.mission"
    big.write_text("# padding\n" * 120_000)
    code, out = rtaa("check", str(big))
    assert code == 2 and f"limit of {MAX_FILE_BYTES} bytes" in out


def test_bad_format_option_is_a_usage_error():
    code, _ = rtaa("check", "--format", "xml", str(SPEC_FILES[0]))
    assert code == 2


@pytest.mark.parametrize("command", ["check", "fmt", "graph"])
def test_every_command_has_help(command):
    code, out = rtaa(command, "--help")
    assert code == 0 and "Usage:" in out and len(out.splitlines()) > 4


def test_graph_prints_dot():
    code, out = rtaa("graph", str(ROOT / "specs" / "tour.mission"))
    assert code == 0
    assert out.lstrip().startswith("digraph") and "cluster" in out


def test_fmt_check_reports_unformatted_file_and_changes_nothing(tmp_path):
    spec = tmp_path / "messy.mission"
    messy = (ROOT / "specs" / "adjacent_early.mission").read_text().replace("    ", "  ")
    spec.write_text(messy)
    code, out = rtaa("fmt", "--check", str(spec))
    assert code == 1 and "would reformat" in out
    assert spec.read_text() == messy


def test_fmt_rewrites_to_a_fixed_point(tmp_path):
    spec = tmp_path / "messy.mission"
    spec.write_text((ROOT / "specs" / "tour.mission").read_text().replace("    ", "\t"))
    assert rtaa("fmt", str(spec))[0] == 0
    once = spec.read_text()
    assert rtaa("fmt", "--check", str(spec))[0] == 0
    assert spec.read_text() == once
    assert "# A tour of the language" in once  # comments survive


def test_no_traceback_from_the_installed_command_on_garbage(tmp_path):
    garbage = tmp_path / "garbage.mission"
    garbage.write_bytes(b"mission \xc3\x28 { road { lanes 4 ")
    proc = subprocess.run(
        [sys.executable, "-m", "rtaa.cli", "check", str(garbage)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr


def test_the_shipped_specs_are_in_canonical_form():
    code, out = rtaa("fmt", "--check", *map(str, SPEC_FILES))
    assert code == 0, out
