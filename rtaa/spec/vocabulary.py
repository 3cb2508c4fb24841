"""The words and tokens of the mission language, read from `mission.lark` itself.

Editors need the vocabulary of the grammar: the TextMate grammar in
``editors/vscode`` is tested against it, and the language server completes
from it, so neither can drift from the parser.
"""

from __future__ import annotations

import re
from functools import cache

from lark.lexer import PatternRE, PatternStr

from rtaa.spec.formula import VARIABLES
from rtaa.spec.parser import _parser
from rtaa.spec.schema import CHECKPOINT, FALLBACK, FAULT, RESTRICTED, SECTIONS
from rtaa.spec.units import UNITS

__all__ = ["Vocabulary", "vocabulary"]

_WORD = re.compile(r"[A-Za-z_]+")


class Vocabulary:
    """The grammar's keywords by role, its operators, and the names a file may use."""

    def __init__(self) -> None:
        terminals = {t.name: t.pattern for t in _parser().terminals}
        self.sections = _alternatives(terminals["SECTION_KIND"])
        """Block keywords: ``road``, ``traffic``, … (the SECTION_KIND terminal)."""
        self.regions = _alternatives(terminals["REGION_KIND"])
        """``checkpoint`` and ``restricted`` (the REGION_KIND terminal)."""
        literals = [p.value for p in terminals.values() if isinstance(p, PatternStr)]
        self.words = frozenset(w for w in literals if _WORD.fullmatch(w))
        """Every other keyword, written as a string in the grammar's rules."""
        self.symbols = frozenset(w for w in literals if not _WORD.fullmatch(w))
        """Punctuation and operators written as strings: ``{``, ``->``, ``..``, …"""
        self.comparisons = _alternatives(terminals["CMP"])
        """The comparison operators (the CMP terminal)."""
        self.patterns = {
            name: terminals[name].value for name in ("NUMBER", "NAME", "STRING", "UNIT")
        }
        """The regular expressions of the grammar's value terminals."""

    @property
    def keywords(self) -> frozenset[str]:
        """Every reserved word."""
        return self.words | self.sections | self.regions

    @property
    def units(self) -> frozenset[str]:
        """The unit symbols a quantity may carry."""
        return frozenset(UNITS)

    @property
    def variables(self) -> frozenset[str]:
        """The state variables a formula may compare."""
        return frozenset(VARIABLES)

    @property
    def settings(self) -> frozenset[str]:
        """Every setting a block may hold (``lanes``, ``speed_limit``, ``horizon``, …)."""
        tables = [*SECTIONS.values(), CHECKPOINT, RESTRICTED, FALLBACK, FAULT]
        return frozenset(k for t in tables for k in t if _WORD.fullmatch(k)) - self.keywords


def _alternatives(pattern: object) -> frozenset[str]:
    """The literal alternatives of a terminal such as ``(a|b)(?![A-Za-z0-9_])``."""
    if isinstance(pattern, PatternStr):
        return frozenset([pattern.value])
    assert isinstance(pattern, PatternRE)
    body = re.sub(r"\(\?![^)]*\)+$", "", pattern.value)  # drop the trailing lookahead
    body = body.strip("()").removeprefix("?:")
    return frozenset(alt.strip("()") for alt in body.split("|"))


@cache
def vocabulary() -> Vocabulary:
    """The vocabulary of the shipped grammar (built once)."""
    return Vocabulary()
