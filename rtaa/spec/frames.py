"""Mission time counted in whole frames, exactly.

The mission language counts time in simulation frames: frame j is at mission
time j/f exactly (f the `simulation` frequency). A bound ``within t`` covers
the frames j ≥ 0 with j/f ≤ t, that is ⌊t·f⌋ frames after the trigger, and
``time OP q`` compares j/f with q. Both are decided here in exact rational
arithmetic, once, when a mission's automata are built:

- a value written in the spec is read as the shortest decimal that reads back
  as its double (`exact`): the literal as written, for any literal of up to 15
  significant digits, and the exact product for a unit conversion (``0.12 min``
  is 7.2 s, not 7.199999999999999 s);
- a sample's time t is read as the frame nearest to t·f (`frame_of`), so a
  time computed as j·(1/f) in floating point, one ulp off j/f, is frame j;
- a comparison of a frame index j with a rational Q = q·f becomes an integer
  comparison (j ≤ ⌊Q⌋, j ≥ ⌈Q⌉, j == Q only when Q is whole), and is written
  back as a float guard on the sample's time against a half-frame threshold
  (J ± ½)/f. For every t within half a frame of a frame time the float guard
  and the integer comparison agree, so the automaton, the compiled monitor
  kernel and everything else that reads `Sample.time` in seconds keeps working
  on the same compiled guards.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction

from rtaa.errors import ConfigError
from rtaa.spec.formula import (
    AlwaysP,
    BeforeP,
    Cmp,
    Conj,
    Const,
    Disj,
    EventuallyP,
    Neg,
    PatternSpec,
    StateFormula,
    WheneverP,
)
from rtaa.spec.mission import FaultSchedule

__all__ = [
    "FrameCmp",
    "exact",
    "frame_count",
    "frame_of",
    "frame_test",
    "half_frame",
    "on_frames",
    "pattern_on_frames",
    "schedules_on_frames",
    "time_test",
]


@dataclass(frozen=True, slots=True)
class FrameCmp(Cmp):
    """A `Cmp` on ``time`` at a half-frame threshold, standing for the comparison
    ``time written_op written`` of the spec decided on frames (`time_test`).

    It holds exactly as the `Cmp` it is; `written_op` and `written` (s) only say
    what was written, for pictures and messages.
    """

    written_op: str = "<="
    written: float = 0.0


def exact(x: float) -> Fraction:
    """`x` as the shortest decimal that reads back as the same double.

    For a number read from a spec this is the literal as written (up to 15
    significant digits); 0.2 is 1/5, not 0.2000000000000000111….
    """
    return Fraction(repr(float(x)))


def frame_count(seconds: float, frequency: float) -> int:
    """⌊t·f⌋: the number of whole frames in `seconds` (the frames a ``within t``
    bound covers after its trigger), in exact arithmetic."""
    return math.floor(exact(seconds) * exact(frequency))


def frame_of(time: float, frequency: float) -> int | float:
    """The frame nearest to the sample time `time`: ⌊t·f + ½⌋, exactly (a
    non-finite time is its own frame)."""
    if not math.isfinite(time):
        return time
    return math.floor(Fraction(time) * exact(frequency) + Fraction(1, 2))


def frame_test(j: int | float, op: str, seconds: float, frequency: float) -> bool:
    """Whether frame `j` (at time j/f) satisfies ``time OP seconds``, exactly."""
    left: Fraction | float
    right: Fraction | float
    if isinstance(j, float) or not math.isfinite(seconds):
        left, right = j, seconds  # ±inf or nan on one side: the float comparison is exact
    else:
        left, right = Fraction(j), exact(seconds) * exact(frequency)
    return {
        "<": left < right,
        "<=": left <= right,
        ">": left > right,
        ">=": left >= right,
        "==": left == right,
        "!=": left != right,
    }[op]


def half_frame(frames: int, frequency: float, offset: Fraction = Fraction(1, 2)) -> float:
    """(frames + offset)/f as the nearest double; ±inf beyond the doubles."""
    value = (frames + offset) / exact(frequency)
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def time_test(op: str, seconds: float, frequency: float) -> StateFormula:
    """``time OP seconds`` on frames, as a guard on `Sample.time` in seconds.

    With Q = seconds·f exactly: ``j <= Q`` is ``j <= ⌊Q⌋``, which reads
    ``time < (⌊Q⌋ + ½)/f``; the other comparisons likewise. Non-finite bounds
    are left as they are (a float comparison with ±inf or nan is already exact).
    """
    if not math.isfinite(seconds):
        return Cmp("time", op, seconds)
    q = exact(seconds) * exact(frequency)
    low, high = math.floor(q), math.ceil(q)
    if op == "<=":
        return FrameCmp("time", "<", half_frame(low, frequency), op, seconds)
    if op == "<":
        return FrameCmp("time", "<", half_frame(high - 1, frequency), op, seconds)
    if op == ">":
        return FrameCmp("time", ">", half_frame(low, frequency), op, seconds)
    if op == ">=":
        return FrameCmp("time", ">", half_frame(high - 1, frequency), op, seconds)
    if op in ("==", "!="):
        if low != high:
            return Const(op == "!=")  # no frame is at that time
        on = Conj((time_test(">=", seconds, frequency), time_test("<=", seconds, frequency)))
        return on if op == "==" else Neg(on)
    raise ConfigError(f"unknown comparison {op!r}")


def on_frames(f: StateFormula, frequency: float) -> StateFormula:
    """`f` with every ``time OP q`` atom replaced by its frame-exact `time_test`."""
    if isinstance(f, FrameCmp):
        return f  # already on frames
    if isinstance(f, Cmp):
        return time_test(f.op, f.value, frequency) if f.var == "time" else f
    if isinstance(f, Neg):
        return Neg(on_frames(f.operand, frequency))
    if isinstance(f, Conj):
        return Conj(tuple(on_frames(g, frequency) for g in f.operands))
    if isinstance(f, Disj):
        return Disj(tuple(on_frames(g, frequency) for g in f.operands))
    return f


def pattern_on_frames(p: PatternSpec, frequency: float) -> PatternSpec:
    """`p` with its state formulas on frames (its `within` bounds are left to the
    automaton, which turns them into clock guards with `frame_count`)."""
    if isinstance(p, AlwaysP):
        return AlwaysP(on_frames(p.formula, frequency))
    if isinstance(p, EventuallyP):
        return EventuallyP(on_frames(p.formula, frequency), p.within)
    if isinstance(p, BeforeP):
        return BeforeP(on_frames(p.first, frequency), on_frames(p.second, frequency))
    if isinstance(p, WheneverP):
        return WheneverP(
            on_frames(p.trigger, frequency), on_frames(p.response, frequency), p.within
        )
    raise TypeError(f"unknown rule pattern {p!r}")


def schedules_on_frames(
    schedules: tuple[FaultSchedule, ...], frequency: float
) -> tuple[FaultSchedule, ...]:
    """`schedules` with every fault's activation formula on frames, so that
    ``active when time >= 7.4 s`` fires at frame 111 as the language says."""
    return tuple(
        dataclasses.replace(s, faults=tuple(
            dataclasses.replace(f, activation=on_frames(f.activation, frequency))
            for f in s.faults
        ))
        for s in schedules
    )
