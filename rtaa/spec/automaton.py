"""The mission automaton: the product of a mission's predicate automata.

`MissionAutomaton` steps every component of `rtaa.spec.predicates` on one
`Sample` at a time; samples must come in non-decreasing mission time. The
runtime monitor calls `step` on predicted successors, so every location's edges
are compiled once, at construction, into one small Python function (see
`_compile_location`; each guard is `rtaa.spec.formula.evaluate` written as
source): a step evaluates no formula tree, skips components in sinks, and
allocates nothing unless a component moves.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import cast

from rtaa.spec.formula import SOURCE, Sample, StateFormula, evaluate
from rtaa.spec.mission import Mission
from rtaa.spec.predicates import (
    GOAL_REACHED,
    MISSED,
    VISITED,
    ClockGuard,
    Edge,
    Location,
    PredicateAutomaton,
    Update,
    components_of,
)

__all__ = [
    "AutomatonSize",
    "ClockGuard",
    "Edge",
    "Location",
    "MissionAutomaton",
    "MissionState",
    "PredicateAutomaton",
    "Update",
    "run",
]


# --- compiling locations to Python ------------------------------------------------

# A location's transition function: (sample, register) -> (target, register),
# or None when the component stays where it is.
_Fire = Callable[[Sample, float], "tuple[int, float] | None"]

_FIELDS = frozenset(Sample.__slots__)


def _number(x: float) -> str:
    # repr of a float reads back exactly; inf and nan are names in the namespace.
    return repr(float(x))


def _field(name: str) -> str:
    if name not in _FIELDS:
        raise ValueError(f"cannot compile a read of {name!r}")
    return f"s.{name}"


def _source(f: StateFormula) -> str:
    """The formula as one Python expression over ``s``, equal to ``f.holds(s)``: the
    one definition (`rtaa.spec.formula.evaluate`) written as source."""
    return evaluate(f, SOURCE, _field)


_REGISTER_AFTER = {Update.KEEP: "r", Update.SET: "s.time", Update.CLEAR: "0.0"}


def _compile_location(edges: tuple[Edge, ...]) -> _Fire | None:
    """One function trying `edges` in order; None for a location without edges
    (a sink), which the product then skips without a call."""
    if not edges:
        return None
    lines = ["def fire(s, r):"]
    for e in edges:
        condition = _source(e.guard)
        if e.clock is not None:
            # The same expression as the reference's `t_j - t_i <= within`.
            condition = f"(s.time - r {e.clock.op} {_number(e.clock.bound)}) and {condition}"
        lines.append(f"    if {condition}:")
        lines.append(f"        return ({int(e.target)}, {_REGISTER_AFTER[e.update]})")
    lines.append("    return None")
    namespace: dict[str, object] = {"inf": math.inf, "nan": math.nan}
    exec(compile("\n".join(lines), "<rtaa.spec.automaton>", "exec"), namespace)
    return cast(_Fire, namespace["fire"])


# --- the product ------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class MissionState:
    """z_t: one location and one register value per component (0.0 if unused)."""

    locations: tuple[int, ...]
    registers: tuple[float, ...]


@dataclass(frozen=True)
class AutomatonSize:
    """How big a product is. Its reachable states cannot be counted: registers
    are real-valued."""

    locations_sum: int
    """Locations of all components together."""
    locations_product: int
    """Location tuples of the product (an upper bound on its reachable locations)."""
    transitions: int
    """Edges of all components together (implicit "stay" self-loops not counted)."""


class MissionAutomaton:
    """The product of a mission's predicate automata.

    `step` is pure and returns the very same state object when no component
    moves, so a caller may cheaply compare or cache states.
    """

    def __init__(
        self, components: Iterable[PredicateAutomaton], order: tuple[str, ...] = ()
    ) -> None:
        """Product of `components`; `order` names the checkpoints the "order"
        component awaits, location k awaiting order[k] (as `components_of` builds it)."""
        self.components: tuple[PredicateAutomaton, ...] = tuple(components)
        """The predicate automata, in the order of the state's tuples."""
        self._fire: tuple[tuple[_Fire | None, ...], ...] = tuple(
            tuple(_compile_location(a.outgoing(k)) for k in range(len(a.locations)))
            for a in self.components
        )
        self._rejecting = tuple(
            frozenset(k for k, loc in enumerate(a.locations) if loc.rejecting)
            for a in self.components
        )
        self._accepting = tuple(
            frozenset(k for k, loc in enumerate(a.locations) if loc.accepting)
            for a in self.components
        )
        self._checkpoints = tuple(
            (i, a.name.removeprefix("checkpoint "))
            for i, a in enumerate(self.components)
            if a.kind == "checkpoint"
        )
        self._goal = next((i for i, a in enumerate(self.components) if a.kind == "goal"), None)
        self._order = next((i for i, a in enumerate(self.components) if a.kind == "order"), None)
        self._order_names = order
        self._initial = MissionState((0,) * len(self.components), (0.0,) * len(self.components))

    @classmethod
    def from_mission(cls, mission: Mission) -> MissionAutomaton:
        """The mission automaton of `mission`."""
        return cls(components_of(mission), mission.order)

    def initial(self) -> MissionState:
        """The state before the first sample: every component in location 0."""
        return self._initial

    def step(self, state: MissionState, sample: Sample) -> MissionState:
        """The state after reading `sample` (time must not precede the last sample's)."""
        locations = state.locations
        registers = state.registers
        new_locations: list[int] | None = None
        new_registers: list[float] = []
        for i, table in enumerate(self._fire):
            fire = table[locations[i]]
            if fire is None:
                continue
            moved = fire(sample, registers[i])
            if moved is None:
                continue
            if new_locations is None:
                new_locations, new_registers = list(locations), list(registers)
            new_locations[i], new_registers[i] = moved
        if new_locations is None:
            return state
        return MissionState(tuple(new_locations), tuple(new_registers))

    def is_rejecting(self, state: MissionState) -> bool:
        """Some component is in a rejecting location: the mission can no longer succeed."""
        return any(loc in rej for loc, rej in zip(state.locations, self._rejecting, strict=True))

    def is_accepting(self, state: MissionState) -> bool:
        """Every component is accepting: a trace ending here is a mission success."""
        return all(loc in acc for loc, acc in zip(state.locations, self._accepting, strict=True))

    def violations(self, state: MissionState) -> tuple[str, ...]:
        """Names of the components in rejecting locations, in component order."""
        return tuple(
            a.name
            for a, loc, rej in zip(self.components, state.locations, self._rejecting, strict=True)
            if loc in rej
        )

    def visited(self, state: MissionState) -> frozenset[str]:
        """Names of the checkpoints visited (in their lane and range, by their deadline)."""
        return frozenset(name for i, name in self._checkpoints if state.locations[i] == VISITED)

    def missed(self, state: MissionState) -> frozenset[str]:
        """Names of the checkpoints missed: range passed or deadline over, unvisited."""
        return frozenset(name for i, name in self._checkpoints if state.locations[i] == MISSED)

    def goal_reached(self, state: MissionState) -> bool:
        """The goal has been reached."""
        return self._goal is not None and state.locations[self._goal] == GOAL_REACHED

    def awaited(self, state: MissionState) -> str | None:
        """The checkpoint the order awaits next; None without an order, or once it
        is done or violated."""
        if self._order is None:
            return None
        k = state.locations[self._order]
        return self._order_names[k] if k < len(self._order_names) else None

    @property
    def size(self) -> AutomatonSize:
        """Sum and product of the components' location counts, and their edge count."""
        counts = [len(a.locations) for a in self.components]
        return AutomatonSize(
            sum(counts), math.prod(counts), sum(len(a.edges) for a in self.components)
        )


def run(mission: Mission, samples: Iterable[Sample]) -> MissionState:
    """The state of `mission`'s automaton after reading `samples` from the initial state."""
    automaton = MissionAutomaton.from_mission(mission)
    state = automaton.initial()
    for sample in samples:
        state = automaton.step(state, sample)
    return state
