"""Golden tests: each broken spec in tests/golden gives exactly the expected diagnostics.

One or more files per diagnostic code; the expectation is the full list of
(code, line, column), so an extra or a lost diagnostic fails as surely as a
wrong place. `multiple_errors` pins that one run reports every error of a file.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rtaa.spec.compile import check_file
from rtaa.spec.diagnostics import CODES

GOLDEN = Path(__file__).resolve().parent / "golden"

EXPECTED: dict[str, list[tuple[str, int, int]]] = {
    "conflict_checkpoint_in_restricted": [("E-CONFLICT", 4, 16)],
    "inert_fault_beyond_road": [("W-INERT", 11, 11)],
    "inert_fault_after_target": [("W-INERT", 11, 11)],
    "start_far_above_limit": [("W-START", 3, 35)],
    "range_step_not_whole_frames": [("E-RANGE", 7, 27)],
    "range_lanes_too_many": [("E-RANGE", 2, 12)],
    "range_overflow_after_conversion": [("E-RANGE", 2, 28)],
    "conflict_start_in_restricted": [("E-CONFLICT", 3, 5)],
    "duplicate_fault": [("E-DUPLICATE", 13, 11)],
    "duplicate_in_order": [("E-DUPLICATE", 8, 21)],
    "duplicate_region": [("E-DUPLICATE", 6, 16)],
    "duplicate_section": [("E-DUPLICATE", 7, 5)],
    "duplicate_setting": [("E-DUPLICATE", 2, 35)],
    "infeasible_checkpoint_behind_start": [("E-INFEASIBLE", 4, 16)],
    "infeasible_deadline": [("E-INFEASIBLE", 4, 49)],
    "infeasible_fuel_budget": [("E-INFEASIBLE", 7, 25)],
    "infeasible_order_backwards": [("E-INFEASIBLE", 8, 5)],
    "infeasible_time_budget": [("E-INFEASIBLE", 7, 14)],
    "io_binary": [("E-IO", 1, 1)],
    "io_empty": [("E-IO", 1, 1)],
    "io_not_utf8": [("E-IO", 1, 1)],
    "kind_at_restricted": [("E-KIND", 9, 22)],
    "kind_fault_target": [("E-KIND", 12, 27)],
    "kind_infeasibility_target": [("E-KIND", 12, 30)],
    "kind_order_restricted": [("E-KIND", 7, 16)],
    "kind_text_for_number": [("E-KIND", 8, 23)],
    "limit_deep_nesting": [("E-LIMIT", 9, 84)],
    "missing_activation": [("E-MISSING", 12, 11)],
    "missing_checkpoint_lane": [("E-MISSING", 4, 16)],
    "missing_fault_target": [("E-MISSING", 12, 11)],
    "missing_road": [("E-MISSING", 1, 9)],
    "multiple_errors": [
        ("E-UNKNOWN", 2, 56),
        ("E-RANGE", 3, 13),
        ("E-UNIT", 4, 33),
        ("E-RANGE", 5, 28),
        ("E-UNIT", 5, 52),
        ("E-DUPLICATE", 6, 16),
        ("E-RANGE", 7, 35),
        ("E-UNDEFINED", 9, 16),
        ("E-DUPLICATE", 9, 21),
        ("E-RANGE", 10, 15),
        ("E-UNKNOWN", 11, 21),
        ("E-UNDEFINED", 14, 14),
        ("E-KIND", 15, 27),
        ("E-UNKNOWN", 15, 63),
        ("E-UNKNOWN", 16, 14),
    ],
    "range_beyond_road": [("E-RANGE", 5, 34)],
    "range_fractional_lanes": [("E-RANGE", 2, 12)],
    "range_inverted_lanes": [("E-RANGE", 5, 26)],
    "range_inverted_stretch": [("E-RANGE", 4, 28)],
    "range_lane_outside_road": [("E-RANGE", 4, 20)],
    "range_negative_step": [("E-RANGE", 8, 26)],
    "range_zero_horizon": [("E-RANGE", 8, 15)],
    "syntax_eq_for_eqeq": [("E-SYNTAX", 9, 25)],
    "syntax_keyword_as_name": [("E-SYNTAX", 4, 16)],
    "syntax_missing_brace": [("E-SYNTAX", 6, 10)],
    "syntax_missing_closing_mission": [("E-SYNTAX", 1, 14)],
    "syntax_missing_value": [("E-SYNTAX", 2, 27)],
    "syntax_misspelt_keyword": [("E-SYNTAX", 4, 5)],
    "syntax_range_one_side_high": [("E-SYNTAX", 5, 28)],
    "syntax_range_one_side_low": [("E-SYNTAX", 5, 26)],
    "syntax_stray_character": [("E-SYNTAX", 2, 20)],
    "syntax_truncated": [("E-SYNTAX", 1, 11)],
    "syntax_two_statements_one_line": [("E-SYNTAX", 2, 54)],
    "syntax_unterminated_string": [("E-SYNTAX", 2, 17)],
    "undefined_fault_target": [("E-UNDEFINED", 12, 27)],
    "undefined_order": [("E-UNDEFINED", 7, 16)],
    "undefined_rule_region": [("E-UNDEFINED", 9, 27)],
    "undefined_schedule_mission": [("E-UNDEFINED", 11, 14)],
    "unit_in_rule": [("E-UNIT", 9, 29)],
    "unit_missing": [("E-UNIT", 4, 33)],
    "unit_on_lane": [("E-UNIT", 3, 18)],
    "unit_unknown": [("E-UNIT", 2, 28)],
    "unit_wrong_dimension": [("E-UNIT", 4, 52)],
    "unknown_fallback": [("E-UNKNOWN", 9, 14)],
    "unknown_fault_type": [("E-UNKNOWN", 12, 14)],
    "unknown_platform_op": [("E-UNKNOWN", 9, 16)],
    "unknown_setting": [("E-UNKNOWN", 2, 35)],
    "unknown_severity": [("E-UNKNOWN", 12, 68)],
    "unknown_variable": [("E-UNKNOWN", 9, 20)],
    "warn_blocked": [("W-BLOCKED", 5, 16)],
    "warn_empty_schedule": [("W-UNUSED", 11, 8)],
    "warn_goal_restricted": [("W-GOAL-RESTRICTED", 6, 5)],
    "warn_horizon": [("W-HORIZON", 8, 5)],
    "warn_vacuous_rule": [("W-VACUOUS", 9, 10)],
}


def test_every_golden_file_has_an_expectation_and_vice_versa():
    assert {p.stem for p in GOLDEN.glob("*.mission")} == set(EXPECTED)


def test_corpus_covers_every_diagnostic_code():
    seen = {code for diags in EXPECTED.values() for code, _, _ in diags}
    assert seen == set(CODES)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_golden(name):
    result = check_file(GOLDEN / f"{name}.mission")
    found = [(d.code, d.span.line, d.span.column) for d in result.diagnostics]
    assert found == EXPECTED[name]
    for d in result.diagnostics:
        assert d.span.line >= 1 and d.span.column >= 1
        assert d.message and d.span.file.endswith(f"{name}.mission")


def test_errors_render_with_a_caret_under_the_span():
    result = check_file(GOLDEN / "unit_unknown.mission")
    [diag] = result.diagnostics
    text = str(diag.span) + ": "
    from rtaa.spec.diagnostics import render

    rendered = render(result.diagnostics, result.source).splitlines()
    assert rendered[0].startswith(text) and "error[E-UNIT]: unknown unit 'meters'" in rendered[0]
    assert rendered[1] == " 2 |     road { lanes 3; length 800 meters; speed_limit 25 m/s }"
    assert rendered[2] == "   |                            ^^^^^^^^^^"
    assert rendered[3] == " = hint: units of length: m, km"
