"""Hypothesis strategies for `.mission` ASTs, as the parser would produce them.

The ASTs are syntactically valid, not semantically: a checkpoint may lack its
lane, a unit may have the wrong dimension, a name may be undefined. They are
what the parser and the formatter must agree on (``parse_text(format_spec(t))
== t``), so they cover every construct of the grammar: every statement kind,
every mission item, all five rule patterns, nested formulas (n-ary ``and`` /
``or`` with two or more operands, nested directly in each other too, which
the parser produces from parenthesised input), fault schedules, and the
awkward values: negative and fractional numbers, huge and tiny exponents,
``-0.0``, strings holding quotes, backslashes, new lines and ``#``.

Names are never keywords (`rtaa.spec.parser.KEYWORDS`); units come from the
unit table (`rtaa.spec.units.UNITS`) or are absent.
"""

from __future__ import annotations

import math

from hypothesis import strategies as st

from rtaa.spec import ast
from rtaa.spec.parser import KEYWORDS, MAX_NESTING
from rtaa.spec.schema import SECTIONS
from rtaa.spec.units import UNITS

__all__ = [
    "COMPARISONS",
    "REGION_KINDS",
    "SECTION_KINDS",
    "blocks",
    "fault_schedules",
    "faults",
    "formulas",
    "idents",
    "mission_decls",
    "mission_items",
    "names",
    "numbers",
    "patterns",
    "quantities",
    "ranges",
    "spec_files",
    "statements",
    "texts",
    "values",
]

COMPARISONS = ("<", "<=", ">", ">=", "==", "!=")
"""The comparison operators of formulas and constraints."""

SECTION_KINDS = tuple(SECTIONS)
"""The unnamed blocks of a mission (``road``, ``traffic``, ...)."""

REGION_KINDS = ("checkpoint", "restricted")
"""The named regions of a mission."""

# Names that real missions use, drawn often so generated ASTs look familiar;
# random names cover the rest of the name syntax.
_FAMILIAR = (
    "A", "B", "C", "R1", "lane", "lanes", "speed", "position", "gap", "ttc", "time",
    "fuel", "length", "target", "duration", "severity", "hazard", "mpc", "by",
    "persistent", "severe", "infeasibility", "_", "x9", "andy", "notable", "order_2",
)  # fmt: skip
_VARIABLES = ("lane", "speed", "gap", "ttc", "position", "time", "fuel")
_FAULT_KINDS = ("checkpoint", "restricted", "infeasibility")
_SEVERITIES = ("mild", "moderate", "severe")


def names() -> st.SearchStrategy[str]:
    """Names: ``[A-Za-z_][A-Za-z0-9_]*``, never a keyword."""
    drawn = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,10}", fullmatch=True)
    return st.one_of(st.sampled_from(_FAMILIAR), drawn).filter(lambda n: n not in KEYWORDS)


def idents() -> st.SearchStrategy[ast.Ident]:
    """`Ident`s of `names`."""
    return names().map(ast.Ident)


def numbers() -> st.SearchStrategy[float]:
    """Finite floats: integers, fractions, any double, decimal exponents up to ±300."""
    return st.one_of(
        st.integers(-10_000, 10_000).map(float),
        st.fractions(min_value=-1000, max_value=1000, max_denominator=64).map(float),
        st.floats(allow_nan=False, allow_infinity=False),
        st.builds(
            lambda mantissa, exponent: float(f"{mantissa}e{exponent}"),
            st.integers(-999, 999),
            st.integers(-300, 300),
        ),
    ).filter(math.isfinite)


def quantities(units: bool | None = None) -> st.SearchStrategy[ast.Quantity]:
    """Quantities; ``units=True`` always has a unit, False never, None either."""
    with_unit = st.builds(ast.Quantity, numbers(), st.sampled_from(tuple(UNITS)))
    bare = st.builds(ast.Quantity, numbers(), st.none())
    if units is None:
        return st.one_of(with_unit, bare)
    return with_unit if units else bare


def ranges() -> st.SearchStrategy[ast.Range]:
    """``low .. high`` (not necessarily ordered, not necessarily one dimension)."""
    return st.builds(ast.Range, quantities(), quantities())


def texts() -> st.SearchStrategy[ast.Text]:
    """String literals, with the characters that need escaping drawn often."""
    tricky = st.sampled_from(['"', "\\", "\n", "\t", "#", "{", "}", ";", "\\n", "é", "\r"])
    chars = st.one_of(tricky, st.characters(codec="utf-8"))
    return st.lists(chars, max_size=12).map(lambda cs: ast.Text("".join(cs)))


def values() -> st.SearchStrategy[ast.Value]:
    """The value of a setting: a quantity, a range, a string or a name."""
    return st.one_of(quantities(), ranges(), texts(), idents())


def _atoms() -> st.SearchStrategy[ast.Formula]:
    variables = st.one_of(st.sampled_from(_VARIABLES), names()).map(ast.Ident)
    # `at goal` / `in goal` name the goal region, the one keyword allowed there.
    regions = st.one_of(idents(), st.just(ast.Ident("goal")))
    return st.one_of(
        st.builds(ast.Bool, st.booleans()),
        st.builds(ast.At, regions),
        st.builds(ast.In, regions),
        st.builds(ast.Compare, variables, st.sampled_from(COMPARISONS), quantities()),
        st.builds(ast.InRange, variables, ranges()),
    )


def _nesting(formula: ast.Formula) -> int:
    if isinstance(formula, ast.Not):
        return 1 + _nesting(formula.operand)
    if isinstance(formula, ast.And | ast.Or):
        return 1 + max(_nesting(f) for f in formula.operands)
    return 0


def formulas(max_leaves: int = 8) -> st.SearchStrategy[ast.Formula]:
    """State formulas: atoms under ``not`` and n-ary ``and`` / ``or`` (2–4 operands)."""

    def extend(inner: st.SearchStrategy[ast.Formula]) -> st.SearchStrategy[ast.Formula]:
        operands = st.lists(inner, min_size=2, max_size=4).map(tuple)
        return st.one_of(
            st.builds(ast.Not, inner),
            st.builds(ast.And, operands),
            st.builds(ast.Or, operands),
        )

    # Stay well inside the parser's nesting limit, which the formula shares with
    # the parentheses the formatter adds.
    tree = st.recursive(_atoms(), extend, max_leaves=max_leaves)
    return tree.filter(lambda f: _nesting(f) <= MAX_NESTING // 4)


def patterns() -> st.SearchStrategy[ast.Pattern]:
    """All five rule patterns; bounds with or without a unit."""
    f = formulas()
    return st.one_of(
        st.builds(ast.Always, f),
        st.builds(ast.Never, f),
        st.builds(ast.Eventually, f, st.none() | quantities()),
        st.builds(ast.Before, f, f),
        st.builds(ast.Whenever, f, quantities(), f),
    )


def statements() -> st.SearchStrategy[ast.Statement]:
    """Every statement kind: setting, stretch, constraint, activation."""
    return st.one_of(
        st.builds(ast.Setting, idents(), values()),
        st.builds(ast.Stretch, quantities(), st.none() | quantities()),
        st.builds(ast.Constraint, idents(), st.sampled_from(COMPARISONS), quantities()),
        st.builds(ast.Activation, formulas()),
    )


def blocks(
    statement: st.SearchStrategy[ast.Statement] | None = None, max_size: int = 4
) -> st.SearchStrategy[ast.Block]:
    """Blocks of up to `max_size` statements (empty blocks too)."""
    items = st.lists(statements() if statement is None else statement, max_size=max_size)
    return st.builds(ast.Block, items.map(tuple))


def _fault_statements() -> st.SearchStrategy[ast.Statement]:
    key = lambda name: st.just(ast.Ident(name))  # noqa: E731
    return st.one_of(
        st.builds(ast.Setting, key("target"), idents()),
        st.builds(ast.Activation, formulas()),
        st.builds(ast.Setting, key("duration"), st.just(ast.Ident("persistent"))),
        st.builds(ast.Setting, key("duration"), quantities(units=True)),
        st.builds(ast.Setting, key("severity"), st.sampled_from(_SEVERITIES).map(ast.Ident)),
        st.builds(ast.Setting, key("hazard"), texts()),
    )


def faults() -> st.SearchStrategy[ast.Fault]:
    """``fault NAME: TYPE { ... }`` with fault-like or arbitrary statements."""
    kinds = st.one_of(st.sampled_from(_FAULT_KINDS).map(ast.Ident), idents())
    body = st.one_of(blocks(_fault_statements(), max_size=6), blocks())
    return st.builds(ast.Fault, idents(), kinds, body)


def fault_schedules() -> st.SearchStrategy[ast.FaultSchedule]:
    """``faults NAME for MISSION { fault ... }`` with up to three faults."""
    items = st.lists(faults(), max_size=3).map(tuple)
    return st.builds(ast.FaultSchedule, idents(), idents(), items)


def mission_items() -> st.SearchStrategy[ast.MissionItem]:
    """Every mission item: description, section, region, order, fallback, rule."""
    return st.one_of(
        st.builds(ast.Description, texts()),
        st.builds(ast.Section, st.sampled_from(SECTION_KINDS), blocks()),
        st.builds(ast.Region, st.sampled_from(REGION_KINDS), idents(), blocks()),
        st.builds(ast.Order, st.lists(idents(), min_size=2, max_size=4).map(tuple)),
        st.builds(ast.Fallback, idents(), blocks()),
        st.builds(ast.Rule, idents(), patterns()),
    )


def mission_decls(max_items: int = 8) -> st.SearchStrategy[ast.MissionDecl]:
    """``mission NAME { ... }`` with up to `max_items` items in any order."""
    items = st.lists(mission_items(), max_size=max_items).map(tuple)
    return st.builds(ast.MissionDecl, idents(), items)


def spec_files(max_declarations: int = 3) -> st.SearchStrategy[ast.SpecFile]:
    """Whole files: missions and fault schedules in any order (the empty file too)."""
    declaration = st.one_of(mission_decls(), fault_schedules())
    items = st.lists(declaration, max_size=max_declarations).map(tuple)
    return st.builds(ast.SpecFile, items)
