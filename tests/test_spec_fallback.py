"""The spec's `fallback` block: which fallback, its settings, its deadline, and a kind
that is not registered as a diagnostic with line, column and a hint."""

from __future__ import annotations

import pytest

from rtaa.spec.compile import check_text
from rtaa.spec.format import format_text
from rtaa.spec.mission import FallbackSettings
from rtaa.spec.schema import FALLBACK_KINDS


def spec(fallback: str) -> str:
    return f"""mission m {{
    road {{ lanes 3; length 800 m; speed_limit 25 m/s }}
    start {{ lane 1; position 0 m; speed 20 m/s }}
    goal {{ from 700 m }}
    monitor {{ horizon 4; step 1 s }}
    {fallback}
}}
"""


def errors(result) -> list[tuple[str, int, int, str | None]]:
    return [(d.code, d.span.line, d.span.column, d.hint) for d in result.diagnostics
            if d.code.startswith("E-")]


def test_the_block_chooses_and_configures_the_fallback():
    mission = check_text(spec("fallback mpc { horizon 10; step 0.1 s; deadline 5 ms }")).mission
    assert mission is not None
    settings = mission.fallback
    assert (settings.kind, settings.horizon, settings.step) == ("mpc", 10, 0.1)
    assert settings.deadline == pytest.approx(0.005)


def test_without_a_block_or_a_deadline_the_defaults_hold():
    assert check_text(spec("")).mission.fallback == FallbackSettings()
    conservative = check_text(spec("fallback conservative { }")).mission.fallback
    assert (conservative.kind, conservative.deadline) == ("conservative", 0.02)


@pytest.mark.parametrize(
    ("deadline", "code"),
    [("0 s", "E-RANGE"), ("-1 ms", "E-RANGE"), ("20 s", "E-RANGE"), ("20", "E-UNIT"),
     ("2 m", "E-UNIT")],
)
def test_a_deadline_out_of_range_or_not_a_time_is_a_diagnostic_on_its_line(deadline, code):
    result = check_text(spec(f"fallback mpc {{ deadline {deadline} }}"))
    found = errors(result)
    assert [(c, line) for c, line, _, _ in found] == [(code, 6)]
    assert found[0][2] >= len("    fallback mpc { ") + 1  # the setting or its value


def test_a_kind_that_is_not_known_is_an_unknown_with_line_column_and_hint():
    result = check_text(spec("fallback conservatve { }"))
    assert errors(result) == [("E-UNKNOWN", 6, 14, "did you mean 'conservative'?")]
    assert result.mission is None


def test_the_known_kinds_are_the_shipped_ones_unless_the_caller_gives_the_registry():
    assert set(FALLBACK_KINDS) == {"mpc", "conservative"}
    assert check_text(spec("fallback mpc { }")).ok
    registered = ["conservative", "lanes"]
    found = errors(check_text(spec("fallback mpc { }"), fallback_kinds=registered))
    assert found == [("E-UNKNOWN", 6, 14, "registered: conservative, lanes")]
    assert check_text(spec("fallback lanes { }"), fallback_kinds=registered).ok
    # None: the caller chooses the fallback itself (rtaa run --fallback).
    assert check_text(spec("fallback anything { }"), fallback_kinds=None).ok


def test_the_deadline_survives_formatting():
    text = spec("fallback mpc { horizon 10; deadline 5 ms }")
    formatted = format_text(text, "<string>")
    assert "deadline 5 ms" in formatted
    assert check_text(formatted).mission.fallback == check_text(text).mission.fallback
