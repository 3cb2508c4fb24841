"""`rtaa.errors` and the command line's exit-code table: every error class has a code,
each code is what `rtaa` returns for a real input that raises the class, and no
traceback is ever printed for one."""

from __future__ import annotations

import importlib.util
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

import rtaa.replay
import rtaa.sim.runner  # noqa: F401 - with rtaa.cli, every module that raises an rtaa error
from rtaa import cli, errors
from rtaa.cli import EXIT_CODES, app, exit_code
from rtaa.errors import (
    CampaignError,
    CompilerFailed,
    CompilerUnavailable,
    ConfigError,
    ExecutorUnavailable,
    PolicyError,
    ReplayError,
    ReportError,
    RtaaError,
    SourceUnreadable,
    SpecError,
    TraceUnreadable,
    UnknownName,
)
from rtaa.spec.ast import Span
from rtaa.spec.diagnostics import Diagnostic

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "specs" / "adjacent_early.mission"
runner = CliRunner()


def _subclasses(cls: type) -> set[type]:
    found = set()
    for sub in cls.__subclasses__():
        found |= {sub, *_subclasses(sub)}
    return found


def _error_classes() -> list[type[RtaaError]]:
    """Every class of `rtaa.errors`, which holds every rtaa error."""
    return [c for _, c in inspect.getmembers(errors, inspect.isclass) if issubclass(c, RtaaError)]


def test_every_rtaa_error_is_in_the_one_module_and_says_when_it_is_raised():
    classes = _error_classes()
    assert _subclasses(RtaaError) <= set(classes)
    for cls in classes:
        assert cls.__module__ == "rtaa.errors"
        assert (cls.__doc__ or "").startswith("Raised when"), cls
        assert cls.__name__ in errors.__all__


def test_every_error_class_has_its_own_exit_code():
    assert set(EXIT_CODES) == set(_error_classes())
    assert set(EXIT_CODES.values()) <= {cli.EXIT_ERRORS, cli.EXIT_USAGE, cli.EXIT_INTERNAL}


def test_a_class_that_replaced_a_builtin_error_is_still_one():
    assert issubclass(UnknownName, KeyError) and issubclass(ConfigError, ValueError)
    assert issubclass(CompilerUnavailable, FileNotFoundError)
    assert issubclass(CampaignError, ValueError) and issubclass(ReportError, ValueError)
    assert issubclass(ExecutorUnavailable, RuntimeError)


def test_messages_read_like_the_command_line():
    error = UnknownName("monitor", "rtab", ["none", "rtaa"])
    assert str(error) == "no monitor named 'rtab' registered; did you mean 'rtaa'? (none, rtaa)"
    assert str(UnknownName("thing", "x", [], "known")) == "no thing named 'x' known (none)"
    missing = CompilerUnavailable(2, "no C compiler: 'cc' was not found", "cc")
    assert str(missing) == "no C compiler: 'cc' was not found" and missing.errno == 2


# --- each code, from a real input ----------------------------------------------------


def _cli(*args: str) -> tuple[int, str]:
    result = runner.invoke(app, list(args))
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return result.exit_code, result.output


def _bad_spec(tmp_path: Path) -> Path:
    path = tmp_path / "bad.mission"
    path.write_text("mission m { road { lanes 3 } goal { at 1 km } }\nnot a block\n")
    return path


def _trace(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "trace.jsonl"
    path.write_text(text)
    return path


CASES = {  # class: (the exit code the module docstring of rtaa.cli promises, a command line)
    SpecError: (1, lambda tmp: ("fmt", str(_bad_spec(tmp)))),
    SourceUnreadable: (2, lambda tmp: ("fmt", str(tmp / "missing.mission"))),
    ReplayError: (1, lambda tmp: ("replay", str(_trace(tmp, "{not json\n")))),
    TraceUnreadable: (2, lambda tmp: ("replay", str(tmp / "missing.jsonl"))),
    UnknownName: (2, lambda tmp: ("run", str(SPEC), "--monitor", "no-such-monitor", "-q")),
    ConfigError: (2, lambda tmp: ("run", str(SPEC), "--steps", "0", "-q")),
    PolicyError: (2, lambda tmp: ("run", str(SPEC), "--policy", str(tmp / "m.zip"), "--trust",
                                  "-q")),
    CampaignError: (2, lambda tmp: ("bench", "--methods", "no-such-method", "-q")),
    ReportError: (2, lambda tmp: ("bench", "report", str(tmp))),
    ExecutorUnavailable: (2, lambda tmp: ("bench", "--executor", "ray", "--seeds", "0", "-q")),
}
"""A real command line that raises each class (the compiler's two, which need a fresh
process, are below)."""


@pytest.mark.parametrize("cls", list(CASES), ids=lambda c: c.__name__)
def test_each_exit_code_is_what_the_command_line_returns_for_a_real_input(cls, tmp_path,
                                                                          monkeypatch):
    if cls is ExecutorUnavailable and importlib.util.find_spec("ray") is not None:
        pytest.skip("Ray is installed here: the ray executor starts")
    raised: list[RtaaError] = []
    report = cli._report
    monkeypatch.setattr(cli, "_report", lambda error: (raised.append(error), report(error)))
    expected, command = CASES[cls]
    code, out = _cli(*command(tmp_path))
    assert code == EXIT_CODES[cls] == expected, out
    if cls in (SpecError, SourceUnreadable):  # fmt reports each file and goes on
        return
    assert [type(e) for e in raised] == [cls], out
    assert exit_code(raised[0]) == expected
    message = " ".join(str(raised[0]).split())
    assert out.strip().splitlines()[0] == f"rtaa: error: {message}"


def _process(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    environment = {**os.environ, **env}
    environment.pop("RTAA_DEBUG", None)
    return subprocess.run([sys.executable, "-c", "from rtaa.cli import main; main()", *args],
                          capture_output=True, text=True, timeout=300, env=environment,
                          cwd=ROOT)  # fmt: skip


@pytest.mark.slow  # a fresh process that builds the monitor's kernel
@pytest.mark.parametrize(("cls", "compiler"), [(CompilerUnavailable, "no-cc"),
                                               (CompilerFailed, "false")])
def test_a_compiler_that_cannot_build_is_its_exit_code_without_a_traceback(cls, compiler,
                                                                           tmp_path):
    cc = str(tmp_path / compiler) if compiler == "no-cc" else compiler
    result = _process("run", str(SPEC), "--steps", "1", "--monitor", "rtaa", "-q",
                      env={"CC": cc, "RTAA_CACHE": ""})
    assert result.returncode == EXIT_CODES[cls] == 2  # an error of the environment
    assert "Traceback" not in result.stderr
    expected = "no C compiler" if cls is CompilerUnavailable else "the C compiler failed"
    assert expected in result.stderr.strip().splitlines()[-1]


# --- every class, through the one handler ----------------------------------------------


def _instance(cls: type[RtaaError]) -> RtaaError:
    if cls is UnknownName:
        return UnknownName("thing", "x", ["y"])
    if issubclass(cls, SpecError):
        return cls([Diagnostic("E-IO", Span("f.mission", 1, 1, 1, 2), "no such file")])
    if cls is CompilerUnavailable:
        return cls(2, "no C compiler", "cc")
    return cls("what went wrong")


@pytest.mark.parametrize("cls", sorted(EXIT_CODES, key=lambda c: c.__name__),
                         ids=lambda c: c.__name__)
def test_the_command_line_maps_every_class_to_its_code_and_prints_no_traceback(cls,
                                                                              monkeypatch):
    def raising(*_args: object, **_kwargs: object) -> None:
        raise _instance(cls)

    monkeypatch.setattr(cli, "check_file", raising)
    monkeypatch.delenv("RTAA_DEBUG", raising=False)
    code, out = _cli("graph", str(SPEC))
    assert code == EXIT_CODES[cls]
    assert out.strip()


def test_the_process_prints_one_line_and_the_code_without_a_traceback(tmp_path):
    result = _process("replay", str(tmp_path / "missing.jsonl"), "--horizon", "0", env={})
    assert result.returncode == EXIT_CODES[ConfigError]
    assert result.stderr.strip() == "rtaa: error: --horizon must be in 1 .. 20, found 0"
