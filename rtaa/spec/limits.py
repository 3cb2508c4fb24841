"""The ranges every count and size of a mission must lie in (``E-RANGE``).

`rtaa check` is bounded in time and memory on any input because nothing it
analyses, and nothing `rtaa run` builds from an accepted spec, can grow past
these: a road of at most `LIMITS["road", "lanes"]` lanes, a horizon of at most
20 decisions, and so on. Each range is generous for a highway mission and
written in SI; `docs/language.md` lists them. `out_of_range` is called by
`rtaa.spec.semantics.read_block` for every setting it reads; `frame_findings`
checks, once the simulation frequency is known, that every period is a whole
number of frames (the world holds commands for whole frames).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

from rtaa.spec import ast
from rtaa.spec.diagnostics import Diagnostic
from rtaa.spec.frames import exact

__all__ = ["COUNTS", "LIMITS", "Limit", "count_findings", "frame_findings", "out_of_range"]


@dataclass(frozen=True)
class Limit:
    """An inclusive range [low, high] of a setting, in SI (`low_open`: low excluded)."""

    low: float
    high: float
    unit: str = ""
    """The SI unit the message prints the bounds in ("" for counts)."""
    low_open: bool = False

    def admits(self, value: float) -> bool:
        """`value` lies in the range."""
        above = value > self.low if self.low_open else value >= self.low
        return above and value <= self.high

    def describe(self) -> str:
        """The range as a message prints it: ``1 .. 16`` or ``(0 .. 100000] m``."""
        low, high = _g(self.low), _g(self.high)
        text = f"({low} .. {high}]" if self.low_open else f"{low} .. {high}"
        return f"{text} {self.unit}".rstrip()


def _g(x: float) -> str:
    return f"{x:g}"


LIMITS: dict[tuple[str, str], Limit] = {
    ("road", "lanes"): Limit(1, 16),
    ("road", "length"): Limit(0, 100_000, "m", low_open=True),
    ("road", "speed_limit"): Limit(0, 70, "m/s", low_open=True),
    ("road", "lane_width"): Limit(2.5, 10, "m"),
    ("traffic", "vehicles"): Limit(0, 200),
    ("traffic", "density"): Limit(0, 10, low_open=True),
    ("start", "speed"): Limit(0, 70, "m/s"),
    ("budget", "time"): Limit(0, 3600, "s", low_open=True),
    ("budget", "fuel"): Limit(0, 100, "L", low_open=True),
    ("platform", "gap"): Limit(0, 100, "m"),
    ("platform", "ttc"): Limit(0, 60, "s"),
    ("platform", "road_margin"): Limit(0, 10, "m"),
    ("monitor", "horizon"): Limit(1, 20),
    ("monitor", "step"): Limit(0, 10, "s", low_open=True),
    ("fallback", "horizon"): Limit(1, 100),
    ("fallback", "step"): Limit(0, 5, "s", low_open=True),
    ("simulation", "frequency"): Limit(1, 100, "Hz"),
    ("checkpoint", "by"): Limit(0, 3600, "s", low_open=True),
    ("fault", "duration"): Limit(0, 3600, "s", low_open=True),
}
"""(block, setting) → its range. A block not listed here has no numeric settings
beyond stretches and lanes, which are checked against the road."""

MAX_HORIZON = int(LIMITS["monitor", "horizon"].high)
"""The largest monitor horizon H (also for ``rtaa run --horizon``)."""


def block_of(what: str) -> str:
    """The block kind in a `read_block` description: ``'road'`` → road,
    ``checkpoint 'A'`` → checkpoint."""
    text = what.strip()
    if text.startswith("'"):
        return text.strip("'")
    return text.split(" ", 1)[0]


def out_of_range(block: str, key: str, value: object) -> str | None:
    """Why `value` of setting `key` in `block` is out of its range, or None."""
    limit = LIMITS.get((block, key))
    if limit is None or not isinstance(value, int | float) or isinstance(value, bool):
        return None
    if math.isinf(value) and block == "fault" and key == "duration":
        return None  # 'persistent'
    if limit.admits(float(value)):
        return None
    return f"'{key}' must lie in {limit.describe()}, found {_g(float(value))}"


@dataclass(frozen=True)
class FrameFinding:
    """A period that is not a whole number of frames: which setting, and why."""

    setting: str
    """``monitor.step`` or ``fallback.step``."""
    message: str
    hint: str


def frame_findings(frequency: float, periods: dict[str, float]) -> Iterator[FrameFinding]:
    """Each period in `periods` (by setting name, s) that is not a whole number
    (≥ 1) of frames at `frequency` Hz, exactly."""
    f = exact(frequency)
    for setting, period in periods.items():
        frames = exact(period) * f
        if frames.denominator == 1 and frames >= 1:
            continue
        below = max(1, math.floor(frames))
        options = sorted({below, below + 1})
        choices = " or ".join(f"{_g(float(n / f))} s" for n in options)
        yield FrameFinding(
            setting,
            f"'{setting.split('.')[1]}' {_g(period)} s is not a whole number of frames "
            f"at {_g(frequency)} Hz ({_g(float(frames))} frames)",
            f"the world holds a command for whole frames of 1/{_g(frequency)} s: try {choices}",
        )


COUNTS: dict[str, int] = {
    "declarations": 64,
    "checkpoints": 32,
    "restricted regions": 32,
    "rules": 64,
    "faults in a schedule": 32,
}
"""The most elements of each kind a file may hold (E-LIMIT): what the analyses
enumerate (visiting orders, automaton components, fault models) stays small."""


def count_findings(tree: ast.SpecFile) -> list[Diagnostic]:
    """E-LIMIT for every kind of element a parsed file holds too many of, at the
    first element beyond the limit. Called before any analysis runs."""
    out: list[Diagnostic] = []

    def over(kind: str, nodes: list[ast.Node]) -> None:
        if len(nodes) > COUNTS[kind]:
            out.append(Diagnostic(
                "E-LIMIT", nodes[COUNTS[kind]].span,
                f"{len(nodes)} {kind}; at most {COUNTS[kind]} are allowed",
                "split the mission, or merge elements",
            ))

    over("declarations", list(tree.declarations))
    for d in tree.declarations[: COUNTS["declarations"]]:
        if isinstance(d, ast.MissionDecl):
            regions = [i for i in d.items if isinstance(i, ast.Region)]
            over("checkpoints", [r for r in regions if r.kind == "checkpoint"])
            over("restricted regions", [r for r in regions if r.kind == "restricted"])
            over("rules", [i for i in d.items if isinstance(i, ast.Rule)])
        elif isinstance(d, ast.FaultSchedule):
            over("faults in a schedule", list(d.faults))
    return out
