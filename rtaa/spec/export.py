"""`rtaa export`: a checked `.mission` file in another tool's language.

One target today, ``stl`` (RTAMT discrete-time STL, `rtaa.spec.stl`). A rule the
target cannot express is reported with the file, line and column of the rule
and the reason, and left out of the output rather than written wrongly.
"""

from __future__ import annotations

from dataclasses import dataclass

from rtaa.errors import ConfigError, SpecError, UnknownName
from rtaa.spec import ast
from rtaa.spec.compile import CheckResult
from rtaa.spec.format import format_pattern
from rtaa.spec.parser import parse_text
from rtaa.spec.stl import to_stl

__all__ = ["TARGETS", "Export", "export"]

TARGETS = ("stl",)
"""The languages `rtaa export --to` writes."""


@dataclass(frozen=True)
class Export:
    """The exported text and the rules it could not express."""

    text: str
    problems: tuple[str, ...]
    """One ``file:line:col: rule NAME has no STL form: why`` line per rule left out."""


def export(result: CheckResult, target: str = "stl") -> Export:
    """Export the mission of a checked file (`result.ok` and a mission required)."""
    if target not in TARGETS:
        raise UnknownName("export target", target, TARGETS, "known")
    if result.mission is None or not result.ok:
        raise ConfigError("export needs a file without errors")
    stl = to_stl(result.mission)
    rules = _rules(result)
    written = {name: format_pattern(node.pattern) for name, node in rules.items()}
    problems = []
    for rule in stl.rules:
        if rule.formula is None:
            node = rules.get(rule.name)
            where = str(node.span) if node is not None else result.file
            problems.append(f"{where}: rule {rule.name} has no STL form: {rule.reason}")
    return Export(stl.text(written), tuple(problems))


def _rules(result: CheckResult) -> dict[str, ast.Rule]:
    """The rules as written, by name (empty if the source is not at hand)."""
    if result.source is None:
        return {}
    try:
        tree = parse_text(result.source, result.file)
    except SpecError:
        return {}
    return {
        item.name.name: item
        for decl in tree.declarations
        if isinstance(decl, ast.MissionDecl)
        for item in decl.items
        if isinstance(item, ast.Rule)
    }
