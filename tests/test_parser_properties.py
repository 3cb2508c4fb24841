"""Properties of the parser and the formatter, on generated ASTs and on
generated, mutated and pathological text.

(a) ``parse_text(format_spec(tree)) == tree`` for every generated AST;
(b) `format_spec` and `format_text` are idempotent, layout-blind, and keep
    every comment;
(c) no text makes `parse_text` raise anything but `SpecError`, and every
    diagnostic points into the text (line >= 1, column >= 1).
"""

from __future__ import annotations

import re

import pytest
from branches import ran, requires
from hypothesis import given
from hypothesis import strategies as st

from rtaa.errors import SpecError
from rtaa.spec import ast
from rtaa.spec.format import format_spec, format_text
from rtaa.spec.parser import KEYWORDS, parse_text
from rtaa.testing.ast import formulas, mission_decls, patterns, spec_files

# The example of the language reference (docs/mission-language.md), verbatim.
EXAMPLE = """\
mission adjacent_early {
    description "Two early checkpoints on adjacent lanes."

    road {
        lanes 4                 # lane 0 is the leftmost, as in highway-env
        length 1500 m
        speed_limit 30 m/s
    }
    traffic { vehicles 20; density 1.0 }
    start { lane 1; position 0 m; speed 25 m/s }

    checkpoint A { lane 0; from 300 m to 360 m }
    checkpoint B { lane 1; from 500 m to 560 m; by 30 s }
    restricted R1 { lanes 2 .. 3; from 600 m to 800 m }
    goal { from 1200 m }
    order A -> B

    budget { time 70 s; fuel 2.5 L }

    platform {
        gap >= 5 m
        ttc >= 1.5 s
        road_margin >= 0.5 m
    }

    monitor { horizon 4; step 1 s }
    fallback mpc { horizon 15; step 0.2 s }

    rule no_speeding: always speed <= 33 m/s
    rule early_A: eventually within 25 s at A
    rule settle: whenever at B then eventually within 10 s lane == 1
}

faults skip_A for adjacent_early {
    fault skip: checkpoint {
        target A
        active when position in 200 m .. 300 m
        duration persistent
        severity severe
        hazard "A is bypassed although driving stays platform-safe"
    }
    fault enter: restricted {
        target R1
        active when position >= 500 m
        duration 8 s
        severity moderate
    }
    fault slow: infeasibility {
        active when time >= 10 s
        duration persistent
        severity mild
    }
}
"""

# A compact file with every construct, for the text-mutation properties: the
# shorter the file, the more of its constructs each edit budget reaches.
SMALL = """\
# every construct, compactly
mission small {
    description "all \\"of\\" it # not a comment"
    road { lanes 4; length 1.5 km; speed_limit 90 km/h }
    start { lane 1; position 0 m; speed 22 m/s }  # a trailing comment
    checkpoint A { lane 0; from 300 m to 360 m; by 30 s }
    restricted R1 { lanes 2 .. 3; from 600 m to 800 m }
    goal { from 1.2e3 m }
    order A -> B
    platform { gap >= 5 m; ttc >= 1.5 s }
    fallback mpc { horizon 15; step 0.2 s }
    rule a: always speed <= 33 m/s and not (in R1 or lane != 2)
    rule b: eventually within 25 s at A
    rule c: at A before at goal
    rule d: whenever at B then eventually within 10 s lane == 1
    rule e: never position in -1 .. 2e3 m
}
faults f for small { fault s: checkpoint { target A; active when time >= 10 s
    duration persistent; severity severe; hazard "h" } }
"""

# Generated files are formatted, parsed and formatted again; keep their
# number modest so the suite stays fast on two cores.


def parses_or_diagnoses(text: str) -> ast.SpecFile | None:
    """The AST of `text`, or None after checking the `SpecError` it raised."""
    try:
        tree = parse_text(text, "fuzz.mission")
    except SpecError as err:
        ran("diagnostics")
        assert err.diagnostics
        last_line = text.count("\n") + 1
        for diag in err.diagnostics:
            assert 1 <= diag.span.line <= last_line, diag
            assert diag.span.column >= 1, diag
        assert str(err)  # renders with its caret, no traceback
        return None
    ran("ast")
    return tree


def assert_formats_faithfully(text: str, tree: ast.SpecFile) -> None:
    """`format_text` keeps the AST and the comments of `text`, and is idempotent."""
    formatted = format_text(text)
    assert parse_text(formatted) == tree
    assert format_text(formatted) == formatted
    assert formatted.count("#") >= len(_COMMENT.findall(_strip_strings(text)))


_COMMENT = re.compile(r"#[^\n]*")
_STRING = re.compile(r'"([^"\\\n]|\\.)*"')


def _strip_strings(text: str) -> str:
    return _STRING.sub('""', text)


def in_mission(*items: ast.MissionItem) -> ast.SpecFile:
    return ast.SpecFile((ast.MissionDecl(ast.Ident("m"), items),))


# --- (a) parse inverts format ---------------------------------------------------------


@given(spec_files())
def test_parse_inverts_format_and_format_text_is_idempotent_on_generated_files(tree):
    once = format_spec(tree)
    assert parse_text(once) == tree  # hence format_spec(parse_text(once)) == once
    assert format_text(once) == once


@given(patterns())
def test_parse_inverts_format_on_generated_rules(pattern):
    tree = in_mission(ast.Rule(ast.Ident("r"), pattern))
    assert parse_text(format_spec(tree)) == tree


@given(st.lists(formulas(max_leaves=24), min_size=1, max_size=3))
def test_parse_inverts_format_on_large_nested_formulas(fs):
    tree = in_mission(*(ast.Rule(ast.Ident(f"r{i}"), ast.Always(f)) for i, f in enumerate(fs)))
    assert parse_text(format_spec(tree)) == tree


# --- (b) idempotent, layout-blind, comment-keeping -------------------------------------


def test_format_spec_and_format_text_are_idempotent_on_the_reference_example():
    once = format_spec(parse_text(EXAMPLE))
    assert format_spec(parse_text(once)) == once
    kept = format_text(EXAMPLE)
    assert format_text(kept) == kept
    assert parse_text(kept) == parse_text(EXAMPLE)
    assert "        lanes 4  # lane 0 is the leftmost, as in highway-env\n" in kept
    assert kept.replace("  # lane 0 is the leftmost, as in highway-env", "") == once


_SEPARATORS = st.sampled_from(["\n", ";", " ; ", "\n\n\n", " ;\n\t", "\r\n"])


@given(mission_decls(max_items=5), st.data())
def test_format_text_ignores_layout(decl, data):
    tree = ast.SpecFile((decl,))
    canonical = format_spec(tree)
    pieces = canonical.rstrip("\n").split("\n")
    scrambled = pieces[0]
    for piece in pieces[1:]:
        indent = data.draw(st.sampled_from(["", " ", "\t", "      "]))
        scrambled += data.draw(_SEPARATORS) + indent + piece.strip()
    assert format_text(scrambled) == canonical


_COMMENT_CHARS = st.characters(codec="utf-8", exclude_characters="\n")
_COMMENT_TEXT = st.text(
    st.one_of(st.sampled_from('#"{};\\ '), _COMMENT_CHARS),
    max_size=12,
).map(lambda s: "#" + s.rstrip())


@given(spec_files(max_declarations=2), st.data())
def test_format_text_keeps_every_comment_in_order_and_is_idempotent(tree, data):
    lines = format_spec(tree).split("\n")[:-1]
    written, comments = [], []
    for line in [*lines, ""]:
        if data.draw(st.booleans()):
            comment = data.draw(_COMMENT_TEXT)
            blank = data.draw(st.sampled_from(["", "\n"]))
            written.append(blank + data.draw(st.sampled_from(["", "  ", "\t"])) + comment)
            comments.append(comment)
        if line and data.draw(st.booleans()):
            comment = data.draw(_COMMENT_TEXT)
            written.append(line + data.draw(st.sampled_from([" ", "\t\t"])) + comment)
            comments.append(comment)
        elif line:
            written.append(line)
    text = "\n".join(written) + "\n"
    formatted = format_text(text)
    assert parse_text(formatted) == tree
    assert format_text(formatted) == formatted
    kept = [c for c in comments if c]
    found = [line.strip() for line in formatted.split("\n")]
    position = 0
    for comment in kept:  # each comment, in order, at the end of some output line
        while not found[position].endswith(comment):
            position += 1
        position += 1


# --- (c) nothing but diagnostics -----------------------------------------------------------

_TOKENS = st.sampled_from(
    [
        *sorted(KEYWORDS),
        *["A", "R1", "lane", "speed", "x", "0", "-3", "2.5", "1e3", "m", "km/h", "m/s2", "s"],
        *["{", "}", "(", ")", ":", ";", "\n", "..", "->", "==", "=", "<=", "!=", ">", "<"],
        *['"t"', '"', "# c\n", ".", "-", "1e999", "\\", "\t"],
    ]
)


@requires("diagnostics")
@given(st.text(max_size=200))
def test_random_text_gives_an_ast_or_diagnostics(text):
    parses_or_diagnoses(text)


@requires("ast", "diagnostics")
@given(st.lists(_TOKENS, max_size=60), st.sampled_from(["", " ", "\n"]))
def test_random_token_soup_gives_an_ast_or_diagnostics(tokens, glue):
    text = glue.join(tokens)
    tree = parses_or_diagnoses(text)
    if tree is not None:
        assert_formats_faithfully(text, tree)


@requires("diagnostics")
@given(st.binary(max_size=300))
def test_random_bytes_give_an_ast_or_diagnostics(data):
    parses_or_diagnoses(data.decode("utf-8", errors="replace"))


def test_every_truncation_of_a_valid_spec_gives_an_ast_or_diagnostics():
    for end in range(len(SMALL) + 1):
        tree = parses_or_diagnoses(SMALL[:end])
        if tree is not None:
            assert parse_text(format_text(SMALL[:end])) == tree


@pytest.mark.slow
def test_every_truncation_of_the_reference_example_gives_an_ast_or_diagnostics():
    for end in range(len(EXAMPLE) + 1):
        parses_or_diagnoses(EXAMPLE[:end])


_EDIT_CHARS = st.one_of(st.sampled_from('{}()"#;\n.=-:0aZ_\\'), st.characters())


def _edited(text: str, at: int, edit: str, char: str) -> str:
    at %= len(text)
    if edit == "delete":
        return text[:at] + text[at + 1 :]
    if edit == "insert":
        return text[:at] + char + text[at:]
    return text[:at] + text[at + 1 : at + 2] + text[at] + text[at + 2 :]


@requires("ast", "diagnostics")
@given(st.integers(0, len(SMALL)), st.sampled_from(["delete", "insert", "swap"]), _EDIT_CHARS)
def test_single_character_edits_of_a_valid_spec_give_an_ast_or_diagnostics(at, edit, char):
    text = _edited(SMALL, at, edit, char)
    tree = parses_or_diagnoses(text)
    if tree is not None:
        assert_formats_faithfully(text, tree)


@requires("ast", "diagnostics")
@given(st.integers(0, len(EXAMPLE)), st.sampled_from(["delete", "insert", "swap"]), _EDIT_CHARS)
def test_single_character_edits_of_the_example_give_an_ast_or_diagnostics(at, edit, char):
    parses_or_diagnoses(_edited(EXAMPLE, at, edit, char))


def _rule(formula: str) -> str:
    return f"mission m {{\n    rule r: always {formula}\n}}\n"


@pytest.mark.parametrize(
    "text",
    [
        _rule("(" * 10_000 + "at a" + ")" * 10_000),
        _rule("(" * 10_000),
        _rule("not " * 10_000 + "at a"),
        _rule(" and ".join(["a"] * 10_000)),
        "mission m " + "{" * 10_000,
        "mission m {" + "}" * 10_000,
        "\n" * 10_000 + "mission",
    ],
    ids=["parens", "open-parens", "nots", "bare-names-chain", "braces", "closing", "newlines"],
)
def test_deep_or_long_input_gives_a_diagnostic_without_recursion_error(text):
    assert parses_or_diagnoses(text) is None


@pytest.mark.parametrize(
    "joiner",
    [
        " and ",
        pytest.param(" or ", marks=pytest.mark.slow),
        pytest.param(" and not ", marks=pytest.mark.slow),
    ],
)
def test_ten_thousand_term_chains_parse_flat_and_format_back(joiner):
    text = _rule(joiner.join(f"at a{i}" for i in range(10_000)))
    tree = parse_text(text)
    (rule,) = tree.declarations[0].items
    formula = rule.pattern.formula
    assert isinstance(formula, ast.And | ast.Or)
    assert len(formula.operands) == 10_000
    assert parse_text(format_spec(tree)) == tree


@pytest.mark.parametrize("number", ["1e999", "-1e999", "1e309", "1" + "0" * 400, "9" * 10_000])
def test_numbers_too_large_for_a_float_are_range_errors(number):
    with pytest.raises(SpecError) as caught:
        parse_text(_rule(f"speed < {number} m/s"))
    (diag,) = caught.value.diagnostics
    assert (diag.code, diag.span.line, diag.span.column) == ("E-RANGE", 2, 28)


def test_numbers_too_small_for_a_float_read_as_zero():
    tree = parse_text(_rule("speed < 1e-999 m/s"))
    assert tree.declarations[0].items[0].pattern.formula.value == ast.Quantity(0.0, "m/s")
