"""What the parser says when lark cannot parse: named syntax errors and input limits.

Lexer and parser errors become one ``E-SYNTAX`` diagnostic at the place the
user would fix, with a name for the common mistakes (an unclosed brace, ``=``
for ``==``, ``..`` with one side, a keyword used as a name, a misspelt keyword,
a missing separator); input nested deeper than `MAX_NESTING` is an ``E-LIMIT``
diagnostic, found by scanning the text before anything recurses.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from lark import Lark
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from rtaa.errors import did_you_mean
from rtaa.spec import ast
from rtaa.spec.diagnostics import Diagnostic

__all__ = [
    "KEYWORDS",
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "line_col",
    "nesting_error",
    "point",
    "scan_code",
    "syntax_diagnostic",
]

MAX_NESTING = 64
"""Deepest nesting of parentheses / ``not`` a formula may have."""

MAX_FILE_BYTES = 256 * 1024
"""Largest `.mission` file rtaa reads (and text `check_text` checks), bytes: the
parser reads ~100 KB/s of dense statements, so this bounds a check to seconds
(`bench/fuzz_check.py`); the shipped specs are ~2 KB."""

KEYWORDS = frozenset(
    [
        "mission",
        "faults",
        "for",
        "fault",
        "description",
        "order",
        "fallback",
        "rule",
        "from",
        "to",
        "active",
        "when",
        "always",
        "never",
        "eventually",
        "within",
        "before",
        "whenever",
        "then",
        "at",
        "in",
        "not",
        "and",
        "or",
        "true",
        "false",
        "road",
        "traffic",
        "start",
        "goal",
        "budget",
        "platform",
        "monitor",
        "simulation",
        "checkpoint",
        "restricted",
    ]
)
"""Words that cannot be used as names."""

_TERMINAL_NAMES = {
    "NAME": "a name",
    "NUMBER": "a number",
    "UNIT": "a unit",
    "STRING": 'a string ("...")',
    "CMP": "a comparison (<, <=, >, >=, ==, !=)",
    "_SEP": "a new line or ';'",
    "$END": "the end of the file",
    "SECTION_KIND": "a block (road, traffic, start, goal, budget, platform, monitor)",
    "REGION_KIND": "'checkpoint' or 'restricted'",
}


def point(file: str, line: int, column: int, width: int = 1) -> ast.Span:
    return ast.Span(file, line, column, line, column + max(width, 1))


def line_col(text: str, offset: int) -> tuple[int, int]:
    line = text.count("\n", 0, offset) + 1
    return line, offset - (text.rfind("\n", 0, offset) + 1) + 1


def scan_code(text: str, comments: bool = False) -> Iterator[tuple[int, str]]:
    """Yield (offset, char) of the characters outside strings and comments.

    With `comments`, each comment is also reported once, by its ``#``.
    """
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "#":
            if comments:
                yield i, c
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        if c == '"':
            j = i + 1
            while j < n and text[j] not in '"\n':
                j += 2 if text[j] == "\\" else 1
            i = j + 1
            continue
        yield i, c
        i += 1


_SCOPE_WORDS = re.compile(r"(not|and|or|before|then)(?![A-Za-z0-9_])")


def nesting_error(text: str, file: str) -> Diagnostic | None:
    # A `not` nests until its operand ends, i.e. until the next `and`, `or`,
    # `before` or `then` at its parenthesis level (or that level's `)`), so
    # `not a and not b and ...` stays at depth 1 however long it is.
    depth, pending = 0, [0]  # pending: the open `not`s of each parenthesis level
    for offset, c in scan_code(text):
        if c == "(":
            depth += 1
            pending.append(0)
        elif c == ")":
            if len(pending) > 1:
                depth -= 1 + pending.pop()
        elif c in "\n;{}":
            depth, pending = 0, [0]
        elif c in "nabot" and (offset == 0 or not _word(text[offset - 1])):
            word = _SCOPE_WORDS.match(text, offset)
            if word and word.group(1) == "not":
                depth += 1
                pending[-1] += 1
            elif word:
                depth -= pending[-1]
                pending[-1] = 0
        if depth > MAX_NESTING:
            line, col = line_col(text, offset)
            return Diagnostic(
                "E-LIMIT",
                point(file, line, col),
                f"formula nested deeper than {MAX_NESTING} levels",
                "split the formula into several rules",
            )
    return None


def _word(c: str) -> bool:
    return c.isalnum() or c == "_"


def _unclosed_brace(text: str, upto: int | None = None) -> int | None:
    """Offset of the innermost '{' still open at offset `upto` (default: the end)."""
    stack: list[int] = []
    for offset, c in scan_code(text):
        if upto is not None and offset >= upto:
            break
        if c == "{":
            stack.append(offset)
        elif c == "}" and stack:
            stack.pop()
    return stack[-1] if stack else None


def _expected_words(parser: Lark, expected: set[str]) -> list[str]:
    words = []
    for name in expected:
        try:
            pattern = parser.get_terminal(name).pattern
        except KeyError:
            continue
        if pattern.type == "str":
            words.append(pattern.value)
        elif name in ("SECTION_KIND", "REGION_KIND"):
            words.extend(re.findall(r"[a-z]+", pattern.value.split("(?!")[0]))
    return sorted(words)


def _describe_expected(parser: Lark, expected: set[str]) -> str:
    shown = []
    for name in sorted(expected):
        if name in _TERMINAL_NAMES:
            shown.append(_TERMINAL_NAMES[name])
            continue
        try:
            pattern = parser.get_terminal(name).pattern
        except KeyError:
            continue
        if pattern.type == "str":
            shown.append(f"'{pattern.value}'")
    shown = sorted(set(shown))
    if len(shown) > 6:
        shown = [*shown[:6], "..."]
    return ", ".join(shown)


def syntax_diagnostic(err: UnexpectedInput, text: str, file: str, parser: Lark) -> Diagnostic:
    """One E-SYNTAX diagnostic for a lark error, at the place the user would fix."""
    if isinstance(err, UnexpectedCharacters):
        pos = err.pos_in_stream or 0
        c = text[pos] if pos < len(text) else ""
        span = point(file, err.line, err.column)
        if c == "=":
            return Diagnostic("E-SYNTAX", span, "'=' is not an operator", "use '==' to compare")
        if c == '"':
            return Diagnostic("E-SYNTAX", span, "unterminated string", 'close it with "')
        if c == ".":
            return Diagnostic(
                "E-SYNTAX", span, "'..' needs a value on both sides", "write a range as 'a .. b'"
            )
        shown = repr(c) if c.isprintable() else f"U+{ord(c):04X}"
        return Diagnostic("E-SYNTAX", span, f"unexpected character {shown}")

    assert isinstance(err, UnexpectedToken | UnexpectedEOF)
    expected = set(err.expected)
    token = getattr(err, "token", None)
    at_end = token is None or token.type == "$END"
    if at_end:
        brace = _unclosed_brace(text)
        if brace is not None:
            line, col = line_col(text, brace)
            return Diagnostic(
                "E-SYNTAX",
                point(file, line, col),
                "this '{' is never closed",
                "add the missing '}' at the end of the block",
            )
        line, col = line_col(text, len(text.rstrip()) or 0)
        return Diagnostic(
            "E-SYNTAX",
            point(file, line, col),
            f"unexpected end of file; expected {_describe_expected(parser, expected)}",
        )

    assert token is not None
    value = str(token)
    opened = _unclosed_brace(text, token.start_pos)
    block_start = token.type == "LBRACE" or (value in ("mission", "faults") and opened is not None)
    if block_start and opened is not None:
        line, col = line_col(text, opened)
        return Diagnostic(
            "E-SYNTAX",
            point(file, line, col),
            "this '{' is not closed before the next block",
            f"add '}}' before line {token.line}",
        )
    span = point(file, token.line or 1, token.column or 1, len(value.split("\n")[0]) or 1)
    before = text[: token.start_pos].rstrip(" \t")
    if before.endswith("..") or value == "..":
        where = point(file, *line_col(text, len(before) - 2), 2) if before.endswith("..") else span
        return Diagnostic(
            "E-SYNTAX", where, "'..' needs a value on both sides", "write a range as 'a .. b'"
        )
    if token.type == "RBRACE" and "NUMBER" in expected:
        return Diagnostic("E-SYNTAX", span, "a value is missing before '}'")
    if token.type == "_SEP" and "NUMBER" in expected:
        line, col = line_col(text, len(before))
        return Diagnostic("E-SYNTAX", point(file, line, col), "a value is missing here")
    if "NAME" in expected and value in KEYWORDS:
        return Diagnostic(
            "E-SYNTAX",
            span,
            f"'{value}' is a keyword and cannot be used as a name",
            "choose another name",
        )
    if token.type in ("NAME", "UNIT"):
        hint = did_you_mean(value, _expected_words(parser, expected))
        if hint:
            return Diagnostic("E-SYNTAX", span, f"unknown word '{value}'", hint)
    misspelt = _misspelt_before(text, before, expected, file)
    if misspelt is not None:
        return misspelt
    if (
        "RBRACE" in expected
        and token.type in ("SECTION_KIND", "REGION_KIND")
        and "_SEP" in expected
    ):
        return Diagnostic("E-SYNTAX", span, "statements must be separated by a new line or ';'")
    if "_SEP" in expected and token.type == "NAME":
        return Diagnostic(
            "E-SYNTAX",
            span,
            f"missing ';' or a new line before '{value}'",
            "separate statements with a new line or ';'",
        )
    if "_SEP" in expected and token.type != "_SEP" and not expected - {"_SEP", "RBRACE"}:
        return Diagnostic(
            "E-SYNTAX",
            span,
            f"unexpected '{value}' after a complete statement",
            "separate statements with a new line or ';'",
        )
    shown = value if token.type != "_SEP" else "end of line"
    return Diagnostic(
        "E-SYNTAX",
        span,
        f"unexpected '{shown}'; expected {_describe_expected(parser, expected)}",
    )


def _misspelt_before(text: str, before: str, expected: set[str], file: str) -> Diagnostic | None:
    # `always` misspelt as `allways` lexes as the name a comparison starts
    # with, so the parser only stumbles on the word after it: name the word.
    previous = re.search(r"([A-Za-z_][A-Za-z0-9_]*)$", before)
    if previous is None or not expected <= {"IN", "CMP"} or previous.group(1) in KEYWORDS:
        return None
    hint = did_you_mean(previous.group(1), KEYWORDS)
    if hint is None:
        return None
    line, col = line_col(text, previous.start(1))
    where = point(file, line, col, len(previous.group(1)))
    return Diagnostic("E-SYNTAX", where, f"unknown word '{previous.group(1)}'", hint)
