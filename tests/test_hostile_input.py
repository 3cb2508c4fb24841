"""Hostile input to `rtaa check`, in-process: every limit has a range, every
accepted spec can run, carets land on the right line."""

from __future__ import annotations

from pathlib import Path

import pytest

from rtaa.errors import SpecError
from rtaa.spec.compile import check_text
from rtaa.spec.diagnostics import render
from rtaa.spec.limits import LIMITS
from rtaa.spec.parser import decode_source

BASE = """mission m {
    road { lanes 3; length 1000 m; speed_limit 25 m/s; lane_width 4 m }
    traffic { vehicles 5; density 1 }
    start { lane 1; position 0 m; speed 20 m/s }
    checkpoint A { lane 0; from 200 m to 260 m; by 40 s }
    goal { from 900 m }
    budget { time 80 s; fuel 1 L }
    platform { gap >= 1 m; ttc >= 1 s; road_margin >= 0.5 m }
    monitor { horizon 6; step 1 s }
    fallback mpc { horizon 15; step 0.2 s }
    simulation { frequency 15 Hz }
}

faults f for m {
    fault x: checkpoint {
        target A; active when position in 100 m .. 200 m; duration 5 s; severity mild
    }
}
"""

# Where each (block, setting) of LIMITS is written in BASE, and its unit there.
WRITTEN = {
    ("road", "lanes"): ("lanes 3", "lanes {}", ""),
    ("road", "length"): ("length 1000 m", "length {} m", "m"),
    ("road", "speed_limit"): ("speed_limit 25 m/s", "speed_limit {} m/s", "m/s"),
    ("road", "lane_width"): ("lane_width 4 m", "lane_width {} m", "m"),
    ("traffic", "vehicles"): ("vehicles 5", "vehicles {}", ""),
    ("traffic", "density"): ("density 1", "density {}", ""),
    ("start", "speed"): ("speed 20 m/s", "speed {} m/s", "m/s"),
    ("budget", "time"): ("time 80 s", "time {} s", "s"),
    ("budget", "fuel"): ("fuel 1 L", "fuel {} L", "L"),
    ("platform", "gap"): ("gap >= 1 m", "gap >= {} m", "m"),
    ("platform", "ttc"): ("ttc >= 1 s", "ttc >= {} s", "s"),
    ("platform", "road_margin"): ("road_margin >= 0.5 m", "road_margin >= {} m", "m"),
    ("monitor", "horizon"): ("horizon 6", "horizon {}", ""),
    ("monitor", "step"): ("step 1 s", "step {} s", "s"),
    ("fallback", "horizon"): ("horizon 15", "horizon {}", ""),
    ("fallback", "step"): ("step 0.2 s", "step {} s", "s"),
    ("simulation", "frequency"): ("frequency 15 Hz", "frequency {} Hz", "Hz"),
    ("checkpoint", "by"): ("by 40 s", "by {} s", "s"),
    ("fault", "duration"): ("duration 5 s", "duration {} s", "s"),
}


def _codes(text: str) -> list[str]:
    return [d.code for d in check_text(text).diagnostics]


def test_the_base_spec_is_clean() -> None:
    result = check_text(BASE)
    assert result.ok, render(result.diagnostics, BASE)
    assert not result.diagnostics


def test_every_limit_is_exercised_by_this_test() -> None:
    assert set(WRITTEN) == set(LIMITS)


@pytest.mark.parametrize("setting", sorted(LIMITS), ids=lambda s: ".".join(s))
def test_every_range_rejects_values_beyond_it_and_admits_its_ends(setting) -> None:
    limit = LIMITS[setting]
    original, template, _ = WRITTEN[setting]
    block = setting[0]

    def written(value: float) -> str:
        old = original
        # `horizon` and `step` occur in two blocks: replace the one in `block`.
        text = BASE if block not in ("monitor", "fallback") else BASE.replace(
            f"{block} " if block == "monitor" else "fallback mpc ", "@@", 1)
        marker = text.index("@@") if "@@" in text else 0
        head, tail = text[:marker], text[marker:]
        tail = tail.replace(old, template.format(f"{value:g}" if value != int(value)
                                                 else int(value)), 1)
        return (head + tail).replace("@@", f"{block} " if block == "monitor" else "fallback mpc ")

    if setting in (("monitor", "step"), ("simulation", "frequency")):
        # Alone at its end, with the shortest horizon: the predicted frames stay bounded.
        original_written = written

        def written(value: float) -> str:
            return original_written(value).replace("horizon 6; step", "horizon 1; step")

    above = limit.high * 2 + 1
    assert "E-RANGE" in _codes(written(above)), (setting, above)
    assert "E-RANGE" in _codes(written(limit.low - 1)), setting
    assert "E-RANGE" not in _codes(written(limit.high)), setting


@pytest.mark.parametrize("text", ["length 1e308 km", "length 2e305 km"])
def test_values_that_overflow_after_unit_conversion_are_range_errors(text: str) -> None:
    assert "E-RANGE" in _codes(BASE.replace("length 1000 m", text))


def test_time_in_minutes_that_overflows_is_a_range_error() -> None:
    assert "E-RANGE" in _codes(BASE.replace("time 80 s", "time 1e307 min"))


def test_a_denormal_step_is_a_range_error_not_an_overflow() -> None:
    assert "E-RANGE" in _codes(BASE.replace("step 1 s", "step 5e-324 s"))


@pytest.mark.parametrize(("step", "frequency", "ok"), [
    ("0.3 s", "15 Hz", False), ("0.2 s", "15 Hz", True), ("1 s", "7 Hz", True),
    ("0.1 s", "15 Hz", False), ("0.05 s", "20 Hz", True), ("0.25 s", "10 Hz", False),
])
def test_the_decision_period_must_be_whole_frames(step: str, frequency: str, ok: bool) -> None:
    text = BASE.replace("step 1 s", f"step {step}").replace("frequency 15 Hz",
                                                              f"frequency {frequency}")
    # The conservative fallback plans no steps, so only the decision period is judged.
    text = text.replace("fallback mpc { horizon 15; step 0.2 s }", "fallback conservative")
    assert ("E-RANGE" not in _codes(text)) is ok


@pytest.mark.parametrize(("block", "frequency", "ok"), [
    ("fallback mpc { horizon 15; step 0.2 s }", "15 Hz", True),
    ("fallback mpc { horizon 15; step 0.1 s }", "15 Hz", False),
    ("fallback mpc { horizon 15; step 0.2 s }", "7 Hz", False),
    ("fallback mpc { horizon 15 }", "7 Hz", True),  # the default step, in whole frames
    ("fallback conservative", "7 Hz", True),
])
def test_a_planning_fallbacks_step_must_be_whole_frames(block: str, frequency: str, ok: bool
                                                        ) -> None:
    text = BASE.replace("step 1 s", "step 1 s").replace("frequency 15 Hz", f"frequency {frequency}")
    text = text.replace("fallback mpc { horizon 15; step 0.2 s }", block)
    assert ("E-RANGE" not in _codes(text)) is ok


def test_a_start_inside_a_restricted_region_is_a_conflict() -> None:
    text = BASE.replace("    goal", "    restricted R { lanes 1 .. 2; from 0 m to 50 m }\n    goal")
    assert "E-CONFLICT" in _codes(text)
    beside = BASE.replace("    goal", "    restricted R { lane 2; from 0 m to 50 m }\n    goal")
    assert "E-CONFLICT" not in _codes(beside)


def test_a_start_speed_far_above_the_limit_is_warned() -> None:
    assert "W-START" in _codes(BASE.replace("speed 20 m/s", "speed 45 m/s"))
    assert "W-START" not in _codes(BASE.replace("speed 20 m/s", "speed 26 m/s"))


@pytest.mark.parametrize(("rule", "warned"), [
    ("eventually within 0 s lane == 1", True),
    ("eventually within 0.05 s lane == 1", True),
    ("eventually within 0.0667 s lane == 1", False),
    ("whenever speed > 30 m/s then eventually within 0 s lane == 1", True),
    ("whenever speed > 30 m/s then eventually within 1 s lane == 1", False),
])
def test_a_within_bound_shorter_than_a_frame_is_vacuous(rule: str, warned: bool) -> None:
    text = BASE.replace("    goal", f"    rule r: {rule}\n    goal")
    assert ("W-VACUOUS" in _codes(text)) is warned


@pytest.mark.parametrize(("activation", "inert"), [
    ("position in 1200 m .. 1300 m", True),       # beyond the road
    ("false", True),
    ("lane == 7", True),                          # a lane the road does not have
    ("time >= 100 s", True),                      # beyond the budget
    ("position in 300 m .. 400 m", True),         # after A (200–260 m) is passed
    ("time >= 50 s", True),                       # after A's deadline (40 s)
    ("position in 100 m .. 200 m", False),
    ("time >= 10 s", False),
    ("lane == 2", False),
])
def test_faults_that_can_never_act_are_warned(activation: str, inert: bool) -> None:
    text = BASE.replace("active when position in 100 m .. 200 m", f"active when {activation}")
    assert ("W-INERT" in _codes(text)) is inert


# --- carets and line ends -----------------------------------------------------------


@pytest.mark.parametrize("odd", ["\f", "\v", "\u2028", "\u2029", "\x85", "\x1c", "\x1d", "\x1e"])
def test_odd_line_breaks_in_a_comment_do_not_shift_the_caret_line(odd: str) -> None:
    text = f"# a comment {odd} with an odd break\n" + BASE.replace("lanes 3", "lanes x")
    result = check_text(text)
    (diag,) = [d for d in result.diagnostics if d.code.startswith("E-")]
    shown = render([diag], text).splitlines()[1]
    assert "lanes x" in shown, shown


def test_a_non_utf8_byte_is_placed_by_characters_not_bytes() -> None:
    data = "# ééé\nroad é".encode() + b" \xff\n"
    with pytest.raises(SpecError) as err:
        decode_source(data, "x.mission")
    (diag,) = err.value.diagnostics
    assert (diag.span.line, diag.span.column) == (2, 8)


def test_a_cr_only_file_is_named_as_such(tmp_path: Path) -> None:
    with pytest.raises(SpecError) as err:
        decode_source(BASE.replace("\n", "\r").encode(), "x.mission")
    (diag,) = err.value.diagnostics
    assert diag.code == "E-IO" and "CR only" in diag.message


def test_crlf_files_are_read() -> None:
    text = decode_source(BASE.replace("\n", "\r\n").encode(), "x.mission")
    assert check_text(text).ok


@pytest.mark.parametrize(("written", "exact"), [
    ("7 km/h", (35, 18)), ("100 km/h", (250, 9)), ("0.12 min", (36, 5)), ("1.1 km", (1100, 1)),
])
def test_unit_conversion_is_exact_then_rounded_once(written: str, exact: tuple[int, int]) -> None:
    from fractions import Fraction

    setting = {"km/h": "speed_limit", "min": "time", "km": "length"}[written.split()[1]]
    old = {"speed_limit": "speed_limit 25 m/s", "time": "time 80 s",
           "length": "length 1000 m"}[setting]
    text = BASE.replace(old, f"{setting} {written}").replace("speed 20 m/s", "speed 1 m/s")
    result = check_text(text)
    assert result.mission is not None, render(result.diagnostics, text)
    value = {"speed_limit": result.mission.road.speed_limit, "time": result.mission.budget.time,
             "length": result.mission.road.length}[setting]
    assert value == float(Fraction(*exact))


@pytest.mark.parametrize(("monitor", "frequency", "ok"), [
    ("horizon 20; step 1 s", "15 Hz", True), ("horizon 20; step 10 s", "100 Hz", False),
    ("horizon 2; step 10 s", "15 Hz", True), ("horizon 3; step 10 s", "15 Hz", False),
    ("horizon 3; step 1 s", "100 Hz", True), ("horizon 4; step 1 s", "100 Hz", False),
])
def test_the_monitor_predicts_a_bounded_number_of_frames(monitor, frequency, ok) -> None:
    text = BASE.replace("horizon 6; step 1 s", monitor).replace("frequency 15 Hz",
                                                                f"frequency {frequency}")
    assert ("E-RANGE" not in _codes(text)) is ok
