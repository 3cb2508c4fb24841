"""The VS Code extension's TextMate grammar against `rtaa/spec/mission.lark`, so the two
cannot drift.

Two checks. The keyword, unit and operator lists of the TextMate grammar equal
the parser's (`rtaa.spec.vocabulary`), and its number pattern accepts what the
parser's NUMBER accepts. And a small TextMate tokenizer (single-line ``match``
rules with captures, earliest match first, ties to the first rule, as TextMate
does) colours every shipped spec and every golden file that parses: each token
the parser's lexer produces must land in the scope its kind calls for — a
keyword as a keyword, a name never as one, a number as a number, a unit as a
unit — and every comment as a comment.
"""

from __future__ import annotations

import json
import re
from functools import cache
from pathlib import Path
from typing import Any

import pytest
from lark import Lark, Token
from shared import ROOT

from rtaa.spec.vocabulary import vocabulary

EXTENSION = ROOT / "editors" / "vscode"
GRAMMAR = json.loads((EXTENSION / "syntaxes" / "mission.tmLanguage.json").read_text())
FILES = sorted((ROOT / "specs").glob("*.mission")) + sorted((ROOT / "tests" / "golden").glob("*"))
KEYWORD_SCOPES = ("keyword.", "storage.type.", "constant.language.")


def _rules(grammar: dict[str, Any]) -> list[dict[str, Any]]:
    """The grammar's match rules in the order TextMate tries them."""
    out: list[dict[str, Any]] = []

    def walk(patterns: list[dict[str, Any]]) -> None:
        for p in patterns:
            if "include" in p:
                walk(grammar["repository"][p["include"].removeprefix("#")]["patterns"])
            else:
                assert set(p) <= {"name", "match", "captures", "comment"}, p  # match rules only
                out.append(p)

    walk(grammar["patterns"])
    return out


RULES = [(re.compile(r["match"]), r) for r in _rules(GRAMMAR)]


def tokenize(line: str) -> list[tuple[int, int, str]]:
    """(start, end, scope) of every scoped span of `line`, as TextMate colours it."""
    spans: list[tuple[int, int, str]] = []
    pos = 0
    while pos < len(line):
        matches = [(i, rx.search(line, pos)) for i, (rx, _) in enumerate(RULES)]
        found = [(m.start(), i, m) for i, m in matches if m is not None]
        if not found:
            break
        _, i, m = min(found, key=lambda t: (t[0], t[1]))
        rule = RULES[i][1]
        if "name" in rule:
            spans.append((m.start(), m.end(), rule["name"]))
        for group, capture in rule.get("captures", {}).items():
            if m.group(int(group)) is not None:
                spans.append((m.start(int(group)), m.end(int(group)), capture["name"]))
        pos = max(m.end(), pos + 1)
    return spans


def scope_at(spans: list[tuple[int, int, str]], column: int) -> str | None:
    """The innermost scope over 0-based `column` (a capture over its rule's name)."""
    covering = [s for s in spans if s[0] <= column < s[1]]
    return min(covering, key=lambda s: s[1] - s[0])[2] if covering else None


def _alternations(prefixes: tuple[str, ...]) -> set[str]:
    """The words of the keyword rules (``\\b(a|b|c)\\b``) whose scope has one of `prefixes`."""
    words: set[str] = set()
    for _, rule in RULES:
        if rule.get("name", "").startswith(prefixes) and "captures" not in rule:
            words |= set(re.findall(r"[A-Za-z_]+", rule["match"].replace(r"\b", " ")))
    return words


def test_keywords_are_the_parsers_keywords():
    assert _alternations(KEYWORD_SCOPES) == set(vocabulary().keywords)


def test_units_are_the_languages_units():
    (quantity,) = [r for _, r in RULES if "constant.numeric" in json.dumps(r)]
    units = re.search(r"\(((?:[A-Za-z/0-9]+\|)+[A-Za-z/0-9]+)\)\(\?!", quantity["match"])
    assert units is not None
    assert set(units.group(1).split("|")) == set(vocabulary().units)


def test_a_word_after_a_number_is_a_unit_unless_the_parser_says_it_is_a_keyword():
    (quantity,) = [r for _, r in RULES if "constant.numeric" in json.dumps(r)]
    ours = re.search(r"\(\?!\(\?:([a-z|]+)\)", quantity["match"])
    parsers = re.search(r"\(\?!\(([a-z|]+)\)", vocabulary().patterns["UNIT"])
    assert ours is not None and parsers is not None
    assert set(ours.group(1).split("|")) == set(parsers.group(1).split("|"))


def test_comparisons_are_the_parsers():
    (rule,) = [r for _, r in RULES if r.get("name", "").startswith("keyword.operator.comparison")]
    assert set(rule["match"].strip("()").split("|")) == set(vocabulary().comparisons)


@pytest.mark.parametrize(
    "text", ["0", "12", "-3", "0.5", "1e3", "1.5E-3", "-2.25e+10", "1.", ".5", "1e", "--1", "1.2.3"]
)
def test_numbers_are_the_parsers_numbers(text):
    (quantity,) = [r for _, r in RULES if "constant.numeric" in json.dumps(r)]
    lark_number = re.fullmatch(vocabulary().patterns["NUMBER"], text) is not None
    spans = tokenize(text)
    ours = any(s == (0, len(text), "constant.numeric.mission") for s in spans)
    assert ours == lark_number, (text, spans, quantity["match"])


def _expected(token: Token) -> tuple[str, ...] | None:
    """The scope prefixes a token of this kind may have (None: must not be a keyword)."""
    kind = token.type
    if kind == "NAME":
        return None
    if kind == "NUMBER":
        return ("constant.numeric.",)
    if kind == "UNIT":  # a misspelt unit is marked, as `rtaa check` marks it
        return ("keyword.other.unit.",) if str(token) in vocabulary().units else ("invalid.",)
    if kind == "STRING":
        return ("string.quoted.",)
    if kind == "CMP":
        return ("keyword.operator.comparison.",)
    if str(token) in vocabulary().keywords:
        return KEYWORD_SCOPES
    return ("keyword.operator.", "punctuation.")


@cache
def _parser() -> Lark:
    return Lark.open_from_package("rtaa.spec", "mission.lark", parser="lalr", lexer="contextual",
                                  propagate_positions=True, keep_all_tokens=True)  # fmt: skip


def _parsed_files() -> list[Path]:
    parser, out = _parser(), []
    for path in FILES:
        try:
            text = path.read_text(encoding="utf-8")
            parser.parse(text)
        except Exception:  # the golden files of syntax errors, binary and non-UTF-8 ones
            continue
        if text.strip():
            out.append(path)
    return out


@pytest.mark.parametrize("path", _parsed_files(), ids=lambda p: p.name)
def test_every_token_of_a_file_gets_the_scope_of_its_kind(path):
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    coloured = [tokenize(line) for line in lines]
    seen = 0
    for token in _parser().parse(text).scan_values(lambda v: isinstance(v, Token)):
        if token.type.startswith("_") or token.line is None:
            continue
        scope = scope_at(coloured[token.line - 1], token.column - 1)
        allowed = _expected(token)
        where = f"{path.name}:{token.line}:{token.column} {token.type} {str(token)!r} → {scope}"
        if allowed is None:
            assert scope is None or not scope.startswith(KEYWORD_SCOPES), where
        else:
            assert scope is not None and scope.startswith(allowed), where
        seen += 1
    for number, line in enumerate(lines):
        code = re.sub(r'"(?:[^"\\]|\\.)*"', lambda m: " " * len(m.group()), line)
        if "#" in code:
            column = code.index("#")
            assert scope_at(coloured[number], column) == "comment.line.number-sign.mission"
    assert seen > 0


def test_the_extension_packages_the_grammar_and_the_configuration():
    package = json.loads((EXTENSION / "package.json").read_text())
    (language,) = package["contributes"]["languages"]
    (grammar,) = package["contributes"]["grammars"]
    assert language["extensions"] == [".mission"]
    assert grammar["language"] == language["id"]
    assert grammar["scopeName"] == GRAMMAR["scopeName"] == "source.mission"
    for path in (grammar["path"], language["configuration"], package["main"]):
        assert (EXTENSION / path).is_file(), path
    config = json.loads((EXTENSION / language["configuration"]).read_text())
    assert config["comments"]["lineComment"] == "#"
    assert ["{", "}"] in config["brackets"] and ["(", ")"] in config["brackets"]
    opens = {p["open"] for p in config["autoClosingPairs"]}
    assert opens == {"{", "(", '"'}
    assert package["contributes"]["configuration"]["properties"]["rtaa.server.command"][
        "default"
    ] == ["rtaa", "lsp"]
