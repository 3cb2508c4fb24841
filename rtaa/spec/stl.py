"""A mission's rules as RTAMT discrete-time STL (`rtaa export FILE --to stl`).

The mapping, rule pattern by rule pattern (N = ⌊t·f⌋ frames, `frame_count`):

    always P                              always(P)
    never P                               always(not(P))
    eventually P                          eventually(P)
    eventually within t P                 eventually[0:N](P)
    P before Q                            always((Q) -> once(P))
    whenever P then eventually within t Q always((P) -> eventually[0:N](Q))

The time axis is the frame index: one RTAMT time unit is one simulation frame
(1/f s), samples are fed at time stamps 0, 1, 2, … with RTAMT's default sampling
period of 1, so every ``within`` bound is a whole number of samples, exactly as
the mission language counts it. Atoms become signals, and each is written so
that its robustness is never 0 on the values the signal can take, so the sign
of the robustness always decides the verdict:

- ``at N`` / ``in N``: boolean signals ``at_N`` / ``in_N``, +1 where the atom
  holds and −1 elsewhere, compared with 0;
- ``lane OP k``: the integer signal ``lane`` against a half-integer threshold
  (``lane == 1`` is ``lane > 0.5 and lane < 1.5``);
- ``time OP q``: the integer signal ``frame`` against a half-frame threshold,
  decided in exact arithmetic as `rtaa.spec.frames` does (``time <= 0.2 s`` at
  15 Hz is ``frame < 3.5``);
- ``speed``, ``gap``, ``ttc``, ``position``, ``fuel``: real signals in SI units,
  compared with the written value. At a sample exactly on the threshold the
  robustness is 0 (STL's quantitative semantics cannot tell ``<`` from
  ``<=`` there); ``==`` and ``!=`` on them have no STL form (a satisfied
  equality has robustness 0, never > 0) and the rule is reported, not written.

Finite traces: RTAMT's offline semantics, at time stamp 0 — an unbounded
operator ranges over the samples there are, a bounded one over those of its
window that exist. This is the mission language's finite-trace meaning: a
``within`` window cut off by the end of the trace is not met.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from fractions import Fraction

from rtaa.errors import ConfigError
from rtaa.spec import formula as f
from rtaa.spec.frames import FrameCmp, exact, frame_count, frame_of
from rtaa.spec.mission import Mission

__all__ = ["RTAMT_VERSION", "NoStlForm", "Signal", "StlExport", "StlRule", "to_stl"]

RTAMT_VERSION = "0.4.10"
"""The RTAMT release whose syntax the export is written in (and tested against)."""

_REAL = {
    "speed": "speed, m/s",
    "gap": "distance to the nearest vehicle, m (inf when none)",
    "ttc": "time-to-collision to the vehicle ahead, s (inf when none)",
    "position": "longitudinal position of the vehicle's centre, m",
    "fuel": "fuel used since the start, L",
}


class NoStlForm(Exception):
    """Raised when a construct has no faithful STL form; the message says why."""


@dataclass(frozen=True)
class Signal:
    """One input signal of the exported specification."""

    name: str
    domain: str
    """RTAMT's domain type: ``int`` or ``float``."""
    meaning: str
    atom: f.AtRegion | f.Overlaps | None = field(default=None, compare=False)
    """The region atom a boolean signal stands for; None for a state variable."""

    def value(self, sample: f.Sample, frame: int) -> float:
        """The signal's value at `sample`, which is at frame `frame`."""
        if self.atom is not None:
            return 1.0 if self.atom.holds(sample) else -1.0
        if self.name == "frame":
            return float(frame)
        return float(getattr(sample, self.name))


@dataclass(frozen=True)
class StlRule:
    """One rule: its STL formula, or why it has none."""

    name: str
    formula: str | None
    reason: str | None = None
    """Why there is no STL form (None when `formula` is given)."""

    @property
    def output(self) -> str:
        """The output signal that carries the rule's robustness."""
        return f"rule_{self.name}"


@dataclass(frozen=True)
class StlExport:
    """The rules of one mission in RTAMT discrete-time STL."""

    mission: str
    frequency: float
    """Simulation frames per second: one RTAMT time unit is 1/frequency s."""
    rules: tuple[StlRule, ...]
    signals: tuple[Signal, ...]
    """The input signals the formulas read, in order of first use."""

    @property
    def exported(self) -> tuple[StlRule, ...]:
        """The rules that have an STL form."""
        return tuple(r for r in self.rules if r.formula is not None)

    def declarations(self) -> list[str]:
        """RTAMT's declarations of the inputs and of every rule's output."""
        lines = [f"input {s.domain} {s.name}" for s in self.signals]
        lines += [f"output float {r.output}" for r in self.exported]
        return [*lines, "output float rules"]

    def text(self, written: dict[str, str] | None = None) -> str:
        """The specification as RTAMT parses it; `written` maps a rule's name to
        its source text, quoted above its formula."""
        written = written or {}
        hz = f"{self.frequency:g}"
        out = [
            f"// mission {self.mission}: its rules in RTAMT {RTAMT_VERSION} discrete-time STL"
            " (rtaa export --to stl)",
            f"// Time: one time unit is one simulation frame, 1/{hz} s. Feed frames 0, 1, 2, ...",
            "// at time stamps 0, 1, 2, ... (RTAMT's default sampling period, 1); [0:N] is N",
            f"// frames, and 'within t' is N = floor(t * {hz}) frames, exactly.",
            "// Verdict: the sign of the robustness at time stamp 0 (offline evaluation).",
            "// Signals:",
            *(f"//   {s.name}: {s.meaning}" for s in self.signals),
        ]
        out += self.declarations()
        for r in self.rules:
            source = written.get(r.name)
            if source is not None:
                out.append(f"// rule {r.name}: {source}")
            if r.formula is None:
                out.append(f"// rule {r.name} has no STL form: {r.reason}")
            else:
                out.append(f"{r.output} = {r.formula}")
        outputs = [r.output for r in self.exported]
        conj = " and ".join(outputs) if outputs else "(1 > 0)"
        out.append(f"rules = ({conj})" if len(outputs) > 1 else f"rules = {conj}")
        return "\n".join(out) + "\n"

    def dataset(self, samples: Iterable[f.Sample]) -> dict[str, list[float]]:
        """RTAMT's offline dataset of a trace with one sample per frame from frame 0.

        Raises `ConfigError` when the samples are not frames 0, 1, 2, … in order.
        """
        data: dict[str, list[float]] = {"time": []}
        data.update({s.name: [] for s in self.signals})
        for i, sample in enumerate(samples):
            frame = frame_of(sample.time, self.frequency)
            if frame != i:
                raise ConfigError(
                    f"sample {i} is at frame {frame}: the STL signals need one sample per "
                    "frame from frame 0"
                )
            data["time"].append(float(i))
            for s in self.signals:
                data[s.name].append(s.value(sample, i))
        return data


def to_stl(mission: Mission) -> StlExport:
    """Translate every rule of `mission`; a rule without an STL form says why."""
    writer = _Writer(mission.simulation.frequency)
    rules = []
    for rule in mission.rules:
        try:
            rules.append(StlRule(rule.name, writer.pattern(rule.pattern)))
        except NoStlForm as err:
            rules.append(StlRule(rule.name, None, str(err)))
    return StlExport(mission.name, mission.simulation.frequency, tuple(rules),
                     tuple(writer.signals.values()))  # fmt: skip


class _Writer:
    """Writes patterns and formulas, collecting the signals they read."""

    def __init__(self, frequency: float) -> None:
        self.frequency = frequency
        self.signals: dict[str, Signal] = {}

    def pattern(self, p: f.PatternSpec) -> str:
        """The STL formula of a compiled rule pattern."""
        if isinstance(p, f.AlwaysP):
            return f"always({self.formula(p.formula)})"
        if isinstance(p, f.EventuallyP):
            return f"eventually{self._window(p.within)}({self.formula(p.formula)})"
        if isinstance(p, f.BeforeP):
            return f"always(({self.formula(p.second)}) -> once({self.formula(p.first)}))"
        if isinstance(p, f.WheneverP):
            trigger, response = self.formula(p.trigger), self.formula(p.response)
            return f"always(({trigger}) -> eventually{self._window(p.within)}({response}))"
        raise NoStlForm(f"unknown rule pattern {type(p).__name__}")

    def _window(self, within: float | None) -> str:
        if within is None:
            return ""
        return f"[0:{frame_count(within, self.frequency)}]"

    def formula(self, g: f.StateFormula) -> str:
        """The STL formula of a compiled state formula."""
        if isinstance(g, f.Const):
            return "(1 > 0)" if g.value else "(0 > 1)"
        if isinstance(g, f.Neg):
            return f"not({self.formula(g.operand)})"
        if isinstance(g, f.Conj | f.Disj):
            parts = [self.formula(h) for h in g.operands]
            if not parts:
                return self.formula(f.Const(isinstance(g, f.Conj)))
            joiner = " and " if isinstance(g, f.Conj) else " or "
            return f"({joiner.join(parts)})" if len(parts) > 1 else parts[0]
        if isinstance(g, f.AtRegion):
            return self._region("at", g, _at_meaning(g))
        if isinstance(g, f.Overlaps):
            return self._region("in", g, _in_meaning(g))
        if isinstance(g, FrameCmp):
            return self._time(g.written_op, g.written)
        if isinstance(g, f.Cmp):
            if g.var == "time":
                return self._time(g.op, g.value)
            if g.var == "lane":
                return self._lane(g.op, g.value)
            return self._real(g)
        raise NoStlForm(f"unknown state formula {type(g).__name__}")

    def _use(self, name: str, domain: str, meaning: str, atom: object = None) -> str:
        self.signals.setdefault(name, Signal(name, domain, meaning, atom))  # type: ignore[arg-type]
        return name

    def _region(self, prefix: str, g: f.AtRegion | f.Overlaps, meaning: str) -> str:
        name = self._use(f"{prefix}_{g.name}", "float", meaning, g)
        return f"({name} > 0)"

    def _real(self, g: f.Cmp) -> str:
        if g.op in ("==", "!="):
            raise NoStlForm(
                f"'{g.var} {g.op} ...' on a real-valued signal: a satisfied equality has "
                "robustness 0, never > 0 (write a range, e.g. 'speed in 24.5 m/s .. 25.5 m/s')"
            )
        if not math.isfinite(g.value):
            raise NoStlForm(f"the threshold of '{g.var} {g.op} ...' is not finite")
        name = self._use(g.var, "float", _REAL[g.var])
        return f"({name} {g.op} {_literal(g.value)})"

    def _lane(self, op: str, k: float) -> str:
        name = self._use("lane", "int", "lane index, 0 is the leftmost")
        return _integer_test(name, op, exact(k))

    def _time(self, op: str, seconds: float) -> str:
        hz = f"{self.frequency:g}"
        name = self._use("frame", "int", f"frame index j, at mission time j/{hz} s")
        if not math.isfinite(seconds):
            raise NoStlForm(f"the time bound of 'time {op} ...' is not finite")
        return _integer_test(name, op, exact(seconds) * exact(self.frequency))


def _integer_test(name: str, op: str, q: Fraction) -> str:
    """``j OP q`` for an integer signal j, at half-integer thresholds (never on a value)."""
    low, high = math.floor(q), math.ceil(q)
    if op == "<=":
        return f"({name} < {_half(2 * low + 1)})"
    if op == "<":
        return f"({name} < {_half(2 * high - 1)})"
    if op == ">":
        return f"({name} > {_half(2 * low + 1)})"
    if op == ">=":
        return f"({name} > {_half(2 * high - 1)})"
    if op in ("==", "!="):
        if low != high:
            return "(1 > 0)" if op == "!=" else "(0 > 1)"
        below, above = _half(2 * low - 1), _half(2 * low + 1)
        if op == "==":
            return f"(({name} > {below}) and ({name} < {above}))"
        return f"(({name} < {below}) or ({name} > {above}))"
    raise NoStlForm(f"unknown comparison {op!r}")


def _half(twice: int) -> str:
    """The half-integer twice/2 (twice odd) as an exact RTAMT literal."""
    magnitude = f"{abs(twice) // 2}.5"
    return f"(-{magnitude})" if twice < 0 else magnitude


def _literal(x: float) -> str:
    """`x` as an RTAMT literal that reads back as the same double."""
    text = repr(float(x))
    return f"({text})" if text.startswith("-") else text


def _lanes(low: int, high: int) -> str:
    return f"lane == {low}" if low == high else f"lane in {low} .. {high}"


def _stretch(start: float, end: float) -> str:
    if math.isinf(end):
        return f"position >= {start:g} m"
    return f"{start:g} m <= position <= {end:g} m"


def _at_meaning(g: f.AtRegion) -> str:
    return f"+1 while {_lanes(g.lane_low, g.lane_high)} and {_stretch(g.start, g.end)}, else -1"


def _in_meaning(g: f.Overlaps) -> str:
    return (
        f"+1 while {_stretch(g.start, g.end)} and the footprint y +- {g.half_width:g} m "
        f"overlaps ({g.y_low:g} m, {g.y_high:g} m), else -1"
    )
