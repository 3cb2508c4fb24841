"""The canonical formatter: its style, its numbers, strings and parentheses, and
how it keeps comments."""

from __future__ import annotations

from pathlib import Path

import pytest
from shared import ROOT

from rtaa.errors import SpecError
from rtaa.spec import ast
from rtaa.spec.format import format_formula, format_pattern, format_spec, format_text
from rtaa.spec.parser import parse_text

SHIPPED = sorted((ROOT / "specs").glob("*.mission")) + sorted(
    (ROOT / "tests" / "golden").glob("*.mission")
)

Q = ast.Quantity
a, b, c, d = (ast.At(ast.Ident(n)) for n in "abcd")


def rule_text(pattern: ast.Pattern) -> str:
    """The formatted line of ``rule r: pattern`` inside a mission."""
    tree = ast.SpecFile((ast.MissionDecl(ast.Ident("m"), (ast.Rule(ast.Ident("r"), pattern),)),))
    return format_spec(tree).splitlines()[1].strip()


def comments_of(text: str) -> list[str]:
    """The comments of a formatted text, in order (strings hold no ``#`` in these tests)."""
    return [line[line.index("#") :].rstrip() for line in text.split("\n") if "#" in line]


# --- the canonical style ---------------------------------------------------------


def test_writes_every_block_over_several_lines_with_blank_lines_between_groups():
    text = (
        'mission m { description "d"; road { lanes 4; length 1 km }; traffic { vehicles 3 }\n'
        "checkpoint A { lane 0; from 300 m to 360 m }; goal { from 900 m }; order A -> B\n"
        "budget { time 70 s }; platform { gap >= 5 m }; monitor { horizon 4 }\n"
        "fallback mpc { step 0.2 s }; rule r: always at A; rule s: never in R }\n"
        "faults f for m { fault x: checkpoint { target A; severity mild }; fault y: z {} }"
    )
    assert format_text(text) == (
        "mission m {\n"
        '    description "d"\n'
        "\n"
        "    road {\n"
        "        lanes 4\n"
        "        length 1 km\n"
        "    }\n"
        "    traffic {\n"
        "        vehicles 3\n"
        "    }\n"
        "\n"
        "    checkpoint A {\n"
        "        lane 0\n"
        "        from 300 m to 360 m\n"
        "    }\n"
        "    goal {\n"
        "        from 900 m\n"
        "    }\n"
        "    order A -> B\n"
        "\n"
        "    budget {\n"
        "        time 70 s\n"
        "    }\n"
        "\n"
        "    platform {\n"
        "        gap >= 5 m\n"
        "    }\n"
        "\n"
        "    monitor {\n"
        "        horizon 4\n"
        "    }\n"
        "    fallback mpc {\n"
        "        step 0.2 s\n"
        "    }\n"
        "\n"
        "    rule r: always at A\n"
        "    rule s: never in R\n"
        "}\n"
        "\n"
        "faults f for m {\n"
        "    fault x: checkpoint {\n"
        "        target A\n"
        "        severity mild\n"
        "    }\n"
        "    fault y: z {}\n"
        "}\n"
    )


def test_prints_empty_blocks_on_their_header_line():
    assert format_text("mission m{road{}\n}faults f for m{}") == (
        "mission m {\n    road {}\n}\n\nfaults f for m {}\n"
    )


def test_prints_empty_file_as_empty_text():
    assert format_spec(ast.SpecFile(())) == ""
    assert format_text("\n\n;\n") == ""


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (4.0, "4"),
        (-3.0, "-3"),
        (0.5, "0.5"),
        (1500.0, "1500"),
        (0.1, "0.1"),
        (1e-05, "1e-05"),
        (1e16, "1e+16"),
        (1.5e300, "1.5e+300"),
        (5e-324, "5e-324"),
        (-0.0, "-0"),
        (2.0 / 3.0, "0.6666666666666666"),
    ],
)
def test_prints_numbers_that_read_back_as_the_same_float(value, text):
    compare = ast.Compare(ast.Ident("speed"), "<", Q(value, "m/s"))
    assert format_formula(compare) == f"speed < {text} m/s"
    back = parse_text(f"mission m {{ rule r: always speed < {text} m/s }}")
    assert back.declarations[0].items[0].pattern.formula.value.value == value


@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan")])
def test_refuses_to_print_non_finite_numbers(value):
    with pytest.raises(ValueError, match="cannot hold the number"):
        format_formula(ast.Compare(ast.Ident("speed"), "<", Q(value)))


def test_escapes_quotes_backslashes_newlines_and_tabs_in_strings():
    tree = ast.SpecFile(
        (ast.MissionDecl(ast.Ident("m"), (ast.Description(ast.Text('a "b" \\ c\nd\te # f')),)),)
    )
    text = format_spec(tree)
    assert text.splitlines()[1] == r'    description "a \"b\" \\ c\nd\te # f"'
    assert parse_text(text) == tree


@pytest.mark.parametrize(
    ("formula", "text"),
    [
        (ast.And((a, ast.Or((b, c)))), "at a and (at b or at c)"),
        (ast.Or((a, ast.And((b, c)))), "at a or at b and at c"),
        (ast.And((ast.And((a, b)), c)), "(at a and at b) and at c"),
        (ast.Or((a, ast.Or((b, c)), d)), "at a or (at b or at c) or at d"),
        (ast.Not(ast.And((a, b))), "not (at a and at b)"),
        (ast.Not(ast.Or((a, b))), "not (at a or at b)"),
        (ast.Not(ast.Not(a)), "not not at a"),
        (ast.And((ast.Not(a), ast.Not(b))), "not at a and not at b"),
        (ast.Or((ast.Not(ast.And((a, b))), c)), "not (at a and at b) or at c"),
    ],
)
def test_prints_formulas_with_the_parentheses_the_parser_needs_and_no_more(formula, text):
    assert format_formula(formula) == text
    assert rule_text(ast.Always(formula)) == f"rule r: always {text}"
    assert parse_text(f"mission m {{ rule r: always {text} }}").declarations[0].items[
        0
    ].pattern == ast.Always(formula)


def test_prints_atoms_as_written_in_the_language():
    assert format_formula(ast.Bool(True)) == "true"
    assert format_formula(ast.In(ast.Ident("R1"))) == "in R1"
    inside = ast.InRange(ast.Ident("position"), ast.Range(Q(200.0, "m"), Q(0.3, "km")))
    assert format_formula(inside) == "position in 200 m .. 0.3 km"


def test_parenthesises_formula_after_unitless_bound_when_it_starts_with_a_name():
    lane = ast.Compare(ast.Ident("lane"), "==", Q(1.0))
    assert format_pattern(ast.Eventually(lane, Q(25.0))) == "eventually within 25 (lane == 1)"
    assert format_pattern(ast.Eventually(lane, Q(25.0, "s"))) == "eventually within 25 s lane == 1"
    assert format_pattern(ast.Eventually(ast.Not(lane), Q(25.0))) == (
        "eventually within 25 not lane == 1"
    )
    assert format_pattern(ast.Whenever(a, Q(3.0), ast.And((lane, b)))) == (
        "whenever at a then eventually within 3 (lane == 1 and at b)"
    )


def test_prints_every_pattern_form():
    assert format_pattern(ast.Never(a)) == "never at a"
    assert format_pattern(ast.Eventually(a)) == "eventually at a"
    assert format_pattern(ast.Before(ast.Or((a, b)), c)) == "at a or at b before at c"


# --- comments ---------------------------------------------------------------------


def test_keeps_trailing_comment_on_its_statement_two_spaces_after_it():
    text = "mission m {\n    road {\n        lanes 4              # lane 0 is leftmost   \n"
    text += "    }\n}\n"
    assert format_text(text) == (
        "mission m {\n    road {\n        lanes 4  # lane 0 is leftmost\n    }\n}\n"
    )


def test_moves_comment_of_a_one_line_block_to_its_header_line():
    text = "mission m {\n    traffic { vehicles 20; density 1.0 }  # light traffic\n}\n"
    assert format_text(text) == (
        "mission m {\n    traffic {  # light traffic\n        vehicles 20\n        density 1\n"
        "    }\n}\n"
    )


def test_keeps_comment_after_a_closing_brace_on_that_brace():
    text = "mission m {\n    road {\n        lanes 4\n    }  # end of road\n}\n"
    assert format_text(text) == text


def test_keeps_own_line_comments_above_the_next_statement_at_its_indentation():
    text = "mission m {\n  # the road\n      road {\n# four lanes\n lanes 4\n}\n}\n"
    assert format_text(text) == (
        "mission m {\n    # the road\n    road {\n        # four lanes\n        lanes 4\n    }\n}\n"
    )


def test_keeps_comment_before_a_closing_brace_inside_the_block():
    text = "mission m {\n    road {\n        lanes 4\n# lanes only\n    }\n# no more items\n}\n"
    assert format_text(text) == (
        "mission m {\n    road {\n        lanes 4\n        # lanes only\n    }\n"
        "    # no more items\n}\n"
    )


def test_keeps_comments_at_the_start_and_end_of_the_file_with_their_blank_lines():
    text = "# header\n# second line\n\nmission m {}\n\n\n# footer\n"
    assert format_text(text) == "# header\n# second line\n\nmission m {}\n\n# footer\n"


def test_keeps_one_blank_line_above_a_comment_that_had_one():
    text = "mission m {\n    rule r: always at a\n\n\n    # second rule\n"
    text += "    rule s: never at b\n}\n"
    assert format_text(text) == (
        "mission m {\n    rule r: always at a\n\n    # second rule\n    rule s: never at b\n}\n"
    )


def test_keeps_comments_written_between_a_header_and_its_brace():
    text = "mission m  # the name\n# below the name\n{  # after the brace\n    road {}\n}\n"
    assert format_text(text) == (
        "mission m {  # the name\n    # below the name\n    # after the brace\n    road {}\n}\n"
    )


def test_opens_an_empty_block_that_holds_a_comment():
    text = "mission m {\n    road {\n        # nothing yet\n    }\n    traffic { # none\n}\n}\n"
    assert format_text(text) == (
        "mission m {\n    road {\n        # nothing yet\n    }\n    traffic {  # none\n    }\n}\n"
    )


def test_hash_in_a_string_is_not_taken_for_a_comment():
    text = 'mission m { description "lane #2" }  # real comment\n'
    assert format_text(text) == 'mission m {  # real comment\n    description "lane #2"\n}\n'


def test_format_text_without_comments_equals_format_spec():
    text = "mission m { road { lanes 4 }; rule r: always (at a and at b) and at c }"
    assert format_text(text) == format_spec(parse_text(text))


def test_format_text_of_invalid_text_raises_the_parsers_diagnostics():
    with pytest.raises(SpecError) as caught:
        format_text("mission m {\n    road { lanes = 4 }\n}\n", "bad.mission")
    (diag,) = caught.value.diagnostics
    assert (diag.code, diag.span.file, diag.span.line) == ("E-SYNTAX", "bad.mission", 2)


# --- everything shipped ---------------------------------------------------------------


def _parses(path: Path) -> bool:
    try:
        parse_text(path.read_text(encoding="utf-8"))
    except (SpecError, UnicodeDecodeError):
        return False
    return True


@pytest.mark.parametrize("path", [p for p in SHIPPED if _parses(p)], ids=lambda p: p.name)
def test_every_shipped_spec_formats_idempotently_keeping_its_ast_and_comments(path):
    text = path.read_text(encoding="utf-8")
    formatted = format_text(text, str(path))
    assert format_text(formatted) == formatted
    assert parse_text(formatted) == parse_text(text)
    assert comments_of(formatted) == comments_of(text)
