"""Diagnostics: what rtaa tells a user about a `.mission` file.

A `Diagnostic` has a stable code (``E-…`` for errors, ``W-…`` for warnings), a
`Span`, a message and an optional hint. It prints like a compiler's::

    specs/x.mission:12:22: error[E-UNIT]: expected a length, found a bare number
       12 |     checkpoint A { lane 0; from 300 to 360 m }
          |                                 ^^^
       = hint: write '300 m'

`rtaa.errors.SpecError` carries every diagnostic of a file, so one run reports
all of them.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import StrEnum

from rtaa.errors import ConfigError
from rtaa.spec.ast import Span

__all__ = [
    "CODES",
    "Diagnostic",
    "DiagnosticSeverity",
    "render",
]

CODES: dict[str, str] = {
    "E-IO": "the file cannot be read (missing, unreadable, binary, not UTF-8, empty, too large)",
    "E-SYNTAX": "the text does not follow the grammar",
    "E-LIMIT": "the input exceeds a structural limit (nesting depth)",
    "E-UNIT": "a quantity has an unknown unit, the wrong dimension, or no unit",
    "E-UNDEFINED": "a name is used but never defined",
    "E-DUPLICATE": "a name or setting is defined twice",
    "E-UNKNOWN": "a setting, variable, block kind or value is not part of the language",
    "E-MISSING": "a required block or setting is absent",
    "E-RANGE": "a value lies outside what the road or the language allows",
    "E-KIND": "a name refers to the wrong kind of thing",
    "E-CONFLICT": "two parts of the mission contradict each other",
    "E-INFEASIBLE": "no vehicle can meet an obligation of the mission",
    "W-VACUOUS": "a rule can never hold, or always holds",
    "W-BLOCKED": "restricted regions close every lane over a stretch the mission must cross",
    "W-GOAL-RESTRICTED": "the goal overlaps a restricted region",
    "W-HORIZON": "the monitor looks ahead less than the time to brake from the speed limit",
    "W-UNUSED": "a fault schedule names no fault, or a block is empty",
    "W-INERT": "a fault can never fire, or fires only when it can change nothing",
    "W-START": "the start state is implausible: speed far above the limit, a window "
    "it cannot meet",
}
"""Every diagnostic code rtaa emits, with what it means."""


class DiagnosticSeverity(StrEnum):
    """How bad a diagnostic is: errors fail `rtaa check`, warnings do not (not a fault's
    severity, `rtaa.spec.mission.Severity`)."""

    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True)
class Diagnostic:
    """One finding about a file: code, where, what, and how to fix it."""

    code: str
    span: Span
    message: str
    hint: str | None = None

    def __post_init__(self) -> None:
        if self.code not in CODES:
            raise ConfigError(f"unregistered diagnostic code {self.code!r}")

    @property
    def severity(self) -> DiagnosticSeverity:
        """ERROR for ``E-…`` codes, WARNING for ``W-…``."""
        warning = self.code.startswith("W-")
        return DiagnosticSeverity.WARNING if warning else DiagnosticSeverity.ERROR

    def to_json(self) -> dict[str, object]:
        """The JSON object of ``rtaa check --format json``."""
        return {
            "code": self.code,
            "severity": self.severity.value,
            "file": self.span.file,
            "line": self.span.line,
            "column": self.span.column,
            "end": {"line": self.span.end_line, "column": self.span.end_column},
            "message": self.message,
            "hint": self.hint,
        }


def _caret_block(diag: Diagnostic, lines: Sequence[str]) -> list[str]:
    span = diag.span
    if not 1 <= span.line <= len(lines):
        return []
    # Characters that would move the cursor (form feed, U+2028, …) print as a
    # space: one column each, so the caret stays under its span.
    raw = lines[span.line - 1].rstrip("\r").expandtabs(1)
    text = "".join(c if c.isprintable() else " " for c in raw)
    number = str(span.line)
    pad = " " * len(number)
    start = max(span.column, 1)
    end = span.end_column if span.end_line == span.line else len(text) + 1
    width = max(1, min(end, len(text) + 1) - start)
    return [
        f" {number} | {text}",
        f" {pad} | {' ' * (start - 1)}{'^' * width}",
    ]


def render(diagnostics: Iterable[Diagnostic], source: str | None) -> str:
    """Diagnostics as a compiler prints them, with the source line and a caret."""
    # Split where the lexer counts lines, at "\n" only: str.splitlines() also
    # breaks at form feeds, vertical tabs, U+0085, U+2028 …, which the lexer
    # reads as ordinary characters, and the caret would land on the wrong line.
    lines = source.split("\n") if source is not None else []
    out: list[str] = []
    for d in diagnostics:
        out.append(f"{d.span}: {d.severity.value}[{d.code}]: {d.message}")
        out.extend(_caret_block(d, lines))
        if d.hint:
            out.append(f" = hint: {d.hint}")
    return "\n".join(out)
