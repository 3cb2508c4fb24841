"""Each construct of the mission language parses into the AST it means, and
common mistakes get a named diagnostic at the place to fix."""

from __future__ import annotations

import pytest

from rtaa.errors import SpecError
from rtaa.spec import ast
from rtaa.spec.diagnostics import Diagnostic
from rtaa.spec.parser import parse_text

Q = ast.Quantity
I = ast.Ident  # noqa: E741


def items(body: str) -> tuple[ast.MissionItem, ...]:
    """The items of ``mission m { body }``."""
    tree = parse_text(f"mission m {{\n{body}\n}}\n")
    (decl,) = tree.declarations
    assert isinstance(decl, ast.MissionDecl)
    return decl.items


def statements(block: str) -> tuple[ast.Statement, ...]:
    """The statements of ``road { block }``."""
    (section,) = items(f"road {{ {block} }}")
    assert isinstance(section, ast.Section)
    return section.body.statements


def pattern(text: str) -> ast.Pattern:
    """The pattern of ``rule r: text``."""
    (rule,) = items(f"rule r: {text}")
    assert isinstance(rule, ast.Rule)
    return rule.pattern


def formula(text: str) -> ast.Formula:
    """The formula of ``rule r: always text``."""
    always = pattern(f"always {text}")
    assert isinstance(always, ast.Always)
    return always.formula


def diagnostic(text: str) -> Diagnostic:
    """The one diagnostic `parse_text` reports for `text`."""
    with pytest.raises(SpecError) as caught:
        parse_text(text, "x.mission")
    (diag,) = caught.value.diagnostics
    return diag


# --- declarations and items ---------------------------------------------------


def test_parses_empty_file_and_comment_only_file_to_no_declarations():
    assert parse_text("") == ast.SpecFile(())
    assert parse_text("# nothing here\n\n# at all\n") == ast.SpecFile(())


def test_parses_mission_and_fault_schedule_in_order_written():
    tree = parse_text("faults f for m {}\nmission m {}\n")
    assert tree == ast.SpecFile(
        (ast.FaultSchedule(I("f"), I("m"), ()), ast.MissionDecl(I("m"), ()))
    )


def test_parses_settings_of_every_value_kind():
    assert statements('lanes 4; length 1.5 km; lanes 2 .. 3; target A; hazard "h"') == (
        ast.Setting(I("lanes"), Q(4.0)),
        ast.Setting(I("length"), Q(1.5, "km")),
        ast.Setting(I("lanes"), ast.Range(Q(2.0), Q(3.0))),
        ast.Setting(I("target"), I("A")),
        ast.Setting(I("hazard"), ast.Text("h")),
    )


def test_parses_stretches_with_and_without_end():
    assert statements("from 300 m to 360 m; from 1200 m") == (
        ast.Stretch(Q(300.0, "m"), Q(360.0, "m")),
        ast.Stretch(Q(1200.0, "m")),
    )


def test_parses_ranges_of_quantities_and_of_lane_numbers():
    (setting,) = statements("lanes 0 .. 1")
    assert setting == ast.Setting(I("lanes"), ast.Range(Q(0.0), Q(1.0)))
    (inside,) = statements("active when position in 200 m .. 300 m")
    assert inside == ast.Activation(
        ast.InRange(I("position"), ast.Range(Q(200.0, "m"), Q(300.0, "m")))
    )


@pytest.mark.parametrize("op", ["<", "<=", ">", ">=", "==", "!="])
def test_parses_constraint_with_each_operator(op):
    (platform,) = items(f"platform {{ gap {op} 5 m }}")
    assert platform == ast.Section(
        "platform", ast.Block((ast.Constraint(I("gap"), op, Q(5.0, "m")),))
    )


def test_parses_every_mission_item_kind():
    body = """
    description "two checkpoints"
    road { lanes 4 }
    checkpoint A { lane 0 }
    restricted R1 { lane 2 }
    order A -> B -> C
    fallback mpc { horizon 15 }
    rule r: always at A
    """
    assert items(body) == (
        ast.Description(ast.Text("two checkpoints")),
        ast.Section("road", ast.Block((ast.Setting(I("lanes"), Q(4.0)),))),
        ast.Region("checkpoint", I("A"), ast.Block((ast.Setting(I("lane"), Q(0.0)),))),
        ast.Region("restricted", I("R1"), ast.Block((ast.Setting(I("lane"), Q(2.0)),))),
        ast.Order((I("A"), I("B"), I("C"))),
        ast.Fallback(I("mpc"), ast.Block((ast.Setting(I("horizon"), Q(15.0)),))),
        ast.Rule(I("r"), ast.Always(ast.At(I("A")))),
    )


@pytest.mark.parametrize(
    "kind", ["road", "traffic", "start", "goal", "budget", "platform", "monitor", "simulation"]
)
def test_parses_each_section_kind(kind):
    assert items(f"{kind} {{}}") == (ast.Section(kind, ast.Block(())),)


def test_separates_statements_by_newlines_semicolons_and_comments_alike():
    one_line = statements("lanes 4; length 1 km; speed_limit 30 m/s")
    many_lines = statements("\n  lanes 4\n\n  length 1 km  # a comment\n;;\n  speed_limit 30 m/s\n")
    assert one_line == many_lines
    assert len(one_line) == 3


def test_ignores_comments_everywhere_a_separator_may_stand():
    text = (
        "# file header\n"
        "mission m # after the name\n"
        "{ # after the brace\n"
        "    road # before a block's brace\n"
        "    { lanes 4 } # after a block\n"
        "    # before the closing brace\n"
        "} # at the end\n"
    )
    assert parse_text(text) == parse_text("mission m { road { lanes 4 } }")


def test_hash_inside_string_is_text_not_comment():
    (description,) = items('description "lane #2 # not a comment"')
    assert description == ast.Description(ast.Text("lane #2 # not a comment"))


def test_unescapes_quotes_backslashes_newlines_and_tabs_in_strings():
    (description,) = items(r'description "say \"hi\"\\ then\nnew\tline"')
    assert description == ast.Description(ast.Text('say "hi"\\ then\nnew\tline'))


@pytest.mark.parametrize(
    ("written", "value", "unit"),
    [
        ("12", 12.0, None),
        ("0.5", 0.5, None),
        ("-3", -3.0, None),
        ("1e3", 1000.0, None),
        ("2.5E-2 s", 0.025, "s"),
        ("30 m/s", 30.0, "m/s"),
        ("90 km/h", 90.0, "km/h"),
        ("1.5 min", 1.5, "min"),
        ("2.5 L", 2.5, "L"),
        ("3 m/s2", 3.0, "m/s2"),
        ("15 Hz", 15.0, "Hz"),
        ("300m", 300.0, "m"),
        ("7 furlongs", 7.0, "furlongs"),
    ],
)
def test_parses_numbers_and_keeps_units_as_written(written, value, unit):
    (setting,) = statements(f"x {written}")
    assert setting == ast.Setting(I("x"), Q(value, unit))


# --- rules --------------------------------------------------------------------


def test_parses_all_five_rule_patterns():
    assert pattern("always speed <= 33 m/s") == ast.Always(
        ast.Compare(I("speed"), "<=", Q(33.0, "m/s"))
    )
    assert pattern("never in R1") == ast.Never(ast.In(I("R1")))
    assert pattern("eventually at A") == ast.Eventually(ast.At(I("A")))
    assert pattern("eventually within 25 s at A") == ast.Eventually(ast.At(I("A")), Q(25.0, "s"))
    assert pattern("at A before at B") == ast.Before(ast.At(I("A")), ast.At(I("B")))
    assert pattern("whenever at B then eventually within 10 s lane == 1") == ast.Whenever(
        ast.At(I("B")), Q(10.0, "s"), ast.Compare(I("lane"), "==", Q(1.0))
    )


@pytest.mark.parametrize("op", ["<", "<=", ">", ">=", "==", "!="])
def test_parses_comparison_with_each_operator(op):
    assert formula(f"ttc {op} 1.5 s") == ast.Compare(I("ttc"), op, Q(1.5, "s"))


def test_parses_atoms_in_at_range_true_false_and_goal():
    assert formula("position in 2 km .. 3 km") == ast.InRange(
        I("position"), ast.Range(Q(2.0, "km"), Q(3.0, "km"))
    )
    assert formula("true") == ast.Bool(True)
    assert formula("false") == ast.Bool(False)
    assert formula("at goal") == ast.At(I("goal"))
    assert formula("in goal") == ast.In(I("goal"))


def test_and_binds_tighter_than_or_and_not_tighter_than_and():
    a, b, c = ast.At(I("a")), ast.At(I("b")), ast.At(I("c"))
    assert formula("at a or at b and at c") == ast.Or((a, ast.And((b, c))))
    assert formula("not at a and at b") == ast.And((ast.Not(a), b))
    assert formula("not not at a") == ast.Not(ast.Not(a))


def test_flattens_chains_of_and_and_or_but_not_parenthesised_ones():
    a, b, c = ast.At(I("a")), ast.At(I("b")), ast.At(I("c"))
    assert formula("at a and at b and at c") == ast.And((a, b, c))
    assert formula("at a or at b or at c") == ast.Or((a, b, c))
    assert formula("(at a and at b) and at c") == ast.And((ast.And((a, b)), c))
    assert formula("not (at a or at b)") == ast.Not(ast.Or((a, b)))
    assert formula("((at a))") == a


def test_parses_before_with_disjunctions_on_both_sides():
    a, b, c, d = (ast.At(I(n)) for n in "abcd")
    assert pattern("at a or at b before at c or at d") == ast.Before(ast.Or((a, b)), ast.Or((c, d)))


def test_parses_unitless_within_bound_before_a_parenthesised_comparison():
    assert pattern("eventually within 25 (lane == 1)") == ast.Eventually(
        ast.Compare(I("lane"), "==", Q(1.0)), Q(25.0)
    )


# --- faults ---------------------------------------------------------------------


def test_parses_faults_of_all_three_types_with_every_field():
    text = """
faults f for m {
    fault skip: checkpoint {
        target A
        active when position in 200 m .. 300 m
        duration persistent
        severity severe
        hazard "A is bypassed"
    }
    fault enter: restricted { target R1; active when position >= 500 m; duration 8 s
        severity moderate }
    fault slow: infeasibility { active when time >= 10 s; severity mild }
}
"""
    (schedule,) = parse_text(text).declarations
    assert schedule == ast.FaultSchedule(
        I("f"),
        I("m"),
        (
            ast.Fault(
                I("skip"),
                I("checkpoint"),
                ast.Block(
                    (
                        ast.Setting(I("target"), I("A")),
                        ast.Activation(
                            ast.InRange(I("position"), ast.Range(Q(200.0, "m"), Q(300.0, "m")))
                        ),
                        ast.Setting(I("duration"), I("persistent")),
                        ast.Setting(I("severity"), I("severe")),
                        ast.Setting(I("hazard"), ast.Text("A is bypassed")),
                    )
                ),
            ),
            ast.Fault(
                I("enter"),
                I("restricted"),
                ast.Block(
                    (
                        ast.Setting(I("target"), I("R1")),
                        ast.Activation(ast.Compare(I("position"), ">=", Q(500.0, "m"))),
                        ast.Setting(I("duration"), Q(8.0, "s")),
                        ast.Setting(I("severity"), I("moderate")),
                    )
                ),
            ),
            ast.Fault(
                I("slow"),
                I("infeasibility"),
                ast.Block(
                    (
                        ast.Activation(ast.Compare(I("time"), ">=", Q(10.0, "s"))),
                        ast.Setting(I("severity"), I("mild")),
                    )
                ),
            ),
        ),
    )


def test_records_spans_of_nodes_as_written():
    tree = parse_text("mission m {\n    checkpoint A { lane 0 }\n}\n", "f.mission")
    region = tree.declarations[0].items[0]
    assert (region.span.file, region.span.line, region.span.column) == ("f.mission", 2, 5)
    assert (region.name.span.line, region.name.span.column) == (2, 16)


# --- named syntax errors ------------------------------------------------------------


def test_missing_closing_brace_points_at_the_unclosed_brace():
    diag = diagnostic("mission m {\n    road {\n        lanes 4\n    }\n")
    assert (diag.code, diag.span.line, diag.span.column) == ("E-SYNTAX", 1, 11)
    assert "'{' is never closed" in diag.message
    assert diag.hint == "add the missing '}' at the end of the block"


def test_block_left_open_before_the_next_one_points_at_its_brace():
    diag = diagnostic("mission m {\n    road {\n        lanes 4\n    traffic { vehicles 3 }\n}\n")
    assert (diag.code, diag.span.line, diag.span.column) == ("E-SYNTAX", 2, 10)
    assert "not closed before the next block" in diag.message
    assert diag.hint == "add '}' before line 4"


def test_single_equals_is_named_with_hint_to_use_double_equals():
    diag = diagnostic("mission m {\n    rule r: always lane = 1\n}\n")
    assert (diag.code, diag.span.line, diag.span.column) == ("E-SYNTAX", 2, 25)
    assert "'=' is not an operator" in diag.message
    assert diag.hint == "use '==' to compare"


@pytest.mark.parametrize(
    ("body", "column"),
    [
        ("restricted R { lanes .. 3 }", 26),
        ("restricted R { lanes 2 .. }", 28),
        ("rule r: always position in .. 3 m", 32),
        ("rule r: always position in 2 m ..", 36),
    ],
)
def test_range_with_one_side_is_named_at_the_dots(body, column):
    diag = diagnostic(f"mission m {{\n    {body}\n}}\n")
    assert (diag.code, diag.span.line, diag.span.column) == ("E-SYNTAX", 2, column)
    assert "'..' needs a value on both sides" in diag.message
    assert diag.hint == "write a range as 'a .. b'"


@pytest.mark.parametrize(
    ("text", "word", "line", "column"),
    [
        ("mission m {\n    checkpoint road { lane 1 }\n}\n", "road", 2, 16),
        ("mission m {\n    rule always: always at A\n}\n", "always", 2, 10),
        ("mission and {}\n", "and", 1, 9),
        ("faults f for mission {}\n", "mission", 1, 14),
        ("mission m {\n    rule r: always at checkpoint\n}\n", "checkpoint", 2, 23),
    ],
)
def test_keyword_used_as_name_is_named(text, word, line, column):
    diag = diagnostic(text)
    assert (diag.code, diag.span.line, diag.span.column) == ("E-SYNTAX", line, column)
    assert f"'{word}' is a keyword and cannot be used as a name" in diag.message
    assert diag.hint == "choose another name"


@pytest.mark.parametrize(
    ("text", "word", "keyword", "line", "column"),
    [
        ("mission m {\n    chekpoint A { lane 1 }\n}\n", "chekpoint", "checkpoint", 2, 5),
        ("mision m {\n}\n", "mision", "mission", 1, 1),
        ("faults f for m {\n    falt a: checkpoint {}\n}\n", "falt", "fault", 2, 5),
        ("mission m {\n    rule r: allways at A\n}\n", "allways", "always", 2, 13),
        ("mission m {\n    rule r: eventualy at A\n}\n", "eventualy", "eventually", 2, 13),
        ("faults f for m { fault a: x { active whne at A } }", "whne", "when", 1, 38),
    ],
)
def test_misspelt_keyword_gets_did_you_mean_hint(text, word, keyword, line, column):
    diag = diagnostic(text)
    assert (diag.code, diag.span.line, diag.span.column) == ("E-SYNTAX", line, column)
    assert f"unknown word '{word}'" in diag.message
    assert diag.hint == f"did you mean '{keyword}'?"


def test_two_statements_on_one_line_without_separator_are_named():
    diag = diagnostic("mission m {\n    road { lanes 4 } traffic {}\n}\n")
    assert (diag.code, diag.span.line, diag.span.column) == ("E-SYNTAX", 2, 22)
    assert "separated by a new line or ';'" in diag.message


def test_unterminated_string_is_named_at_its_quote():
    diag = diagnostic('mission m {\n    description "abc\n}\n')
    assert (diag.code, diag.span.line, diag.span.column) == ("E-SYNTAX", 2, 17)
    assert "unterminated string" in diag.message


def test_number_too_large_for_a_float_is_a_range_error_not_infinity():
    diag = diagnostic("mission m {\n    rule r: always speed <= 1e999 m/s\n}\n")
    assert (diag.code, diag.span.line, diag.span.column) == ("E-RANGE", 2, 29)
    assert "1e999 is too large" in diag.message


def test_reports_every_out_of_range_number_of_a_file():
    with pytest.raises(SpecError) as caught:
        parse_text("mission m { road { length 1e400 m; lanes -2e308 } }")
    assert [d.code for d in caught.value.diagnostics] == ["E-RANGE", "E-RANGE"]
