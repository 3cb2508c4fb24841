"""Graphviz DOT for a mission automaton, and a readable rendering of guards.

`to_dot` draws one cluster per predicate automaton: an arrow from a dot into
the initial location, accepting locations as double circles, rejecting ones
filled red, every edge labelled with its guard as `describe` writes it (in the
mission language's own syntax, units included), its clock constraint and its
register update. A location without an enabled edge keeps its location; those
implicit self-loops are not drawn.
"""

from __future__ import annotations

import math

from rtaa.spec.automaton import ClockGuard, Edge, MissionAutomaton, Update
from rtaa.spec.formula import (
    VARIABLES,
    AtRegion,
    Cmp,
    Conj,
    Const,
    Disj,
    Neg,
    Overlaps,
    StateFormula,
)
from rtaa.spec.frames import FrameCmp

__all__ = ["describe", "to_dot"]

_UNITS = {"length": "m", "time": "s", "speed": "m/s", "fuel": "L", "lane index": ""}


def _number(x: float) -> str:
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    short = f"{x:g}"
    return short if float(short) == x else repr(x)


def _quantity(var: str, value: float) -> str:
    unit = _UNITS.get(VARIABLES.get(var, ""), "")
    if var == "lane" and float(value).is_integer():
        return str(int(value))
    return f"{_number(value)} {unit}".rstrip()


def describe(formula: StateFormula) -> str:
    """`formula` as the mission language writes it: ``at A and time <= 30 s``.

    Parentheses appear only where precedence (not > and > or) needs them.
    """
    if isinstance(formula, Const):
        return "true" if formula.value else "false"
    if isinstance(formula, FrameCmp):
        return f"time {formula.written_op} {_quantity('time', formula.written)}"
    if isinstance(formula, Cmp):
        return f"{formula.var} {formula.op} {_quantity(formula.var, formula.value)}"
    if isinstance(formula, AtRegion):
        return f"at {formula.name}"
    if isinstance(formula, Overlaps):
        return f"in {formula.name}"
    if isinstance(formula, Neg):
        return f"not {_operand(formula.operand, tighter_than=Neg)}"
    if isinstance(formula, Conj):
        parts = [_operand(f, tighter_than=Conj) for f in formula.operands]
        return " and ".join(parts) if parts else "true"
    if isinstance(formula, Disj):
        parts = [_operand(f, tighter_than=Disj) for f in formula.operands]
        return " or ".join(parts) if parts else "false"
    raise TypeError(f"unknown state formula {formula!r}")


def _operand(f: StateFormula, tighter_than: type) -> str:
    # `not` binds tightest, then `and`, then `or`; a nested Conj inside a Conj
    # reads the same without parentheses, so only looser operators get them.
    looser = {Neg: (Conj, Disj), Conj: (Disj,), Disj: ()}[tighter_than]
    text = describe(f)
    return f"({text})" if isinstance(f, looser) else text


def _clock(clock: ClockGuard) -> str:
    bound = clock.bound if clock.within is None else clock.within
    return f"time - r {clock.op} {_number(bound)} s"


def _label(edge: Edge) -> str:
    parts = []
    if edge.clock is not None:
        parts.append(_clock(edge.clock))
    if not (isinstance(edge.guard, Const) and edge.guard.value and parts):
        parts.append(describe(edge.guard))
    label = " and ".join(parts)
    if edge.update is Update.SET:
        label += " / r := time"
    elif edge.update is Update.CLEAR:
        label += " / r := 0"
    return label


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def to_dot(automaton: MissionAutomaton, name: str = "mission") -> str:
    """The automaton as a Graphviz ``digraph`` named `name`, one cluster per component."""
    lines = [
        f"digraph {_quote(name)} {{",
        "  rankdir=LR;",
        '  node [shape=circle, fontname="Helvetica", fontsize=11];',
        '  edge [fontname="Helvetica", fontsize=10];',
    ]
    for i, component in enumerate(automaton.components):
        lines += [f"  subgraph cluster_{i} {{", f"    label={_quote(component.name)};"]
        lines.append(f'    c{i}_start [shape=point, label=""];')
        for k, location in enumerate(component.locations):
            attributes = [f"label={_quote(location.name)}"]
            if location.accepting:
                attributes.append("shape=doublecircle")
            if location.rejecting:
                attributes += ["style=filled", 'fillcolor="#f4cccc"', 'color="#cc0000"']
            lines.append(f"    c{i}_l{k} [{', '.join(attributes)}];")
        lines.append(f"    c{i}_start -> c{i}_l0;")
        for e in component.edges:
            lines.append(f"    c{i}_l{e.source} -> c{i}_l{e.target} [label={_quote(_label(e))}];")
        lines.append("  }")
    lines.append("}")
    return "\n".join(lines) + "\n"
