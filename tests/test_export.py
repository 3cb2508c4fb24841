"""`rtaa export --to stl` as a user sees it: the mapping, refusals per rule, exit codes.

The verdicts themselves are held against RTAMT in tests/test_stl_rtamt.py
(`make test-interop`); these tests need no RTAMT.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pytest
from shared import ROOT
from typer.testing import CliRunner

from rtaa.cli import app
from rtaa.spec.compile import check_text, load_mission
from rtaa.spec.formula import Sample
from rtaa.spec.stl import to_stl

runner = CliRunner()

MISSION = """mission m {
    road { lanes 3; length 600 m; speed_limit 25 m/s }
    start { lane 1; position 0 m; speed 20 m/s }
    checkpoint A { lane 0; from 120 m to 180 m }
    restricted R { lanes 2 .. 2; from 240 m to 340 m }
    goal { from 420 m }
    RULES
}
"""


def _export(rules: str) -> tuple[int, str, str, Path]:
    return _run_on(MISSION.replace("RULES", rules))


def _run_on(text: str) -> tuple[int, str, str, Path]:
    path = Path(tempfile.mkdtemp()) / "m.mission"
    path.write_text(text)
    result = runner.invoke(app, ["export", str(path), "--to", "stl"])
    return result.exit_code, result.stdout, result.stderr, path


def _formula(rule: str) -> str:
    mission = check_text(MISSION.replace("RULES", f"rule r: {rule}")).mission
    assert mission is not None
    (exported,) = to_stl(mission).rules
    assert exported.formula is not None, exported.reason
    return exported.formula


def test_tour_exports_every_rule_with_its_signals():
    result = runner.invoke(app, ["export", str(ROOT / "specs" / "tour.mission"), "--to", "stl"])
    assert result.exit_code == 0, result.output
    text = result.stdout
    assert "rule_early_A = eventually[0:375]((at_A > 0))" in text  # 25 s at 15 Hz
    assert "rule_A_first = always(((at_B > 0)) -> once((at_A > 0)))" in text
    assert "input float in_R2" in text and "input int lane" in text
    assert "// rule settle: whenever at B then eventually within 10 s" in text
    assert text.rstrip().endswith("rule_A_first and rule_settle)")


@pytest.mark.parametrize(
    ("rule", "stl"),
    [
        ("always speed <= 20 m/s", "always((speed <= 20.0))"),
        ("never in R", "always(not((in_R > 0)))"),
        ("eventually at goal", "eventually((at_goal > 0))"),
        ("eventually within 0.2 s at A", "eventually[0:3]((at_A > 0))"),  # exactly 3 frames
        ("eventually within 0.25 s at A", "eventually[0:3]((at_A > 0))"),  # 3.75 frames
        ("at A before in R", "always(((in_R > 0)) -> once((at_A > 0)))"),
        ("whenever at A then eventually within 1 s lane == 1",
         "always(((at_A > 0)) -> eventually[0:15](((lane > 0.5) and (lane < 1.5))))"),
        ("always lane != 0", "always(((lane < (-0.5)) or (lane > 0.5)))"),
        ("always lane < 2", "always((lane < 1.5))"),
        ("always time <= 0.2 s", "always((frame < 3.5))"),
        ("always time < 0.2 s", "always((frame < 2.5))"),
        ("always time >= 0.25 s", "always((frame > 3.5))"),
        ("always time == 0.25 s", "always((0 > 1))"),  # no frame is at 0.25 s
        ("always time != 0.25 s", "always((1 > 0))"),
        ("always speed >= -3 m/s", "always((speed >= (-3.0)))"),
        ("always position in 10 m .. 20 m", "always(((position >= 10.0) and (position <= 20.0)))"),
    ],
)
def test_each_construct_maps_to_its_documented_stl_form(rule, stl):
    assert _formula(rule) == stl


def test_equality_on_a_real_signal_is_refused_with_its_place_and_the_rest_still_written():
    rules = "rule ok: always speed <= 20 m/s\n    rule eq: always speed == 20 m/s"
    code, out, err, path = _export(rules)
    assert code == 1
    assert f"{path}:8:5: rule eq has no STL form" in err
    assert "robustness 0" in err and "Traceback" not in err
    assert "rule_ok = always((speed <= 20.0))" in out
    assert "// rule eq has no STL form" in out and "rule_eq =" not in out


def test_a_mission_without_rules_exports_a_true_conjunction():
    code, out, _, _ = _export("")
    assert code == 0
    assert out.rstrip().endswith("rules = (1 > 0)")


def test_unknown_target_is_a_usage_error_with_a_hint():
    result = runner.invoke(app, ["export", str(ROOT / "specs" / "tour.mission"), "--to", "stll"])
    assert result.exit_code == 2
    assert "did you mean 'stl'?" in result.stderr


def test_a_file_with_errors_prints_its_diagnostics_and_exits_1():
    code, out, err, path = _run_on("mission m { road { lanes 3 } ")
    assert code == 1 and out == ""
    assert f"{path}:1:" in err and "Traceback" not in err


def test_a_missing_file_exits_2():
    result = runner.invoke(app, ["export", "/nonexistent/x.mission"])
    assert result.exit_code == 2 and "E-IO" in result.stderr


def test_dataset_has_one_sample_per_frame_and_refuses_a_gap():
    export = to_stl(load_mission(ROOT / "specs" / "tour.mission"))
    f = export.frequency
    samples = [Sample(j * (1 / f), 310.0, 0, 0.0, 20.0) for j in range(3)]
    data = export.dataset(samples)
    assert data["time"] == [0.0, 1.0, 2.0]
    assert data["at_A"] == [1.0, 1.0, 1.0] and data["at_B"] == [-1.0] * 3
    assert data["gap"] == [math.inf] * 3
    with pytest.raises(ValueError, match="one sample per frame"):
        export.dataset([samples[0], samples[2]])
