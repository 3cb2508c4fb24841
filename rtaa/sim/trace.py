"""Episode traces: one JSON line per decision, written and flushed as it happens.

A line is `StepRecord.to_json()`: the decision instant (time, ego state,
platform margins), the three commands of the pipeline (the planner's nominal
command, the command after fault injection, the command executed after the
monitor), the monitor's decision, and the mission progress once the command
has been held. Infinite values (no vehicle ahead: TTC; no vehicle at all: gap)
are written as ``null`` so every line is strict JSON. Nothing time-dependent
(wall-clock timings) is written, so a run is byte-for-byte reproducible.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from rtaa.model.command import Command
from rtaa.monitor.base import Decision

__all__ = ["StepRecord", "TraceWriter"]


def _number(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _command(command: Command) -> dict[str, Any]:
    return {"lane": command.target_lane, "speed": _number(command.target_speed)}


@dataclass(frozen=True)
class StepRecord:
    """One decision of an episode, as the runner saw it."""

    step: int
    """Decision index, from 0."""
    time: float
    """Mission time at the decision, s."""
    ego: tuple[float, float, float, float, int]
    """(x m, y m, heading rad, speed m/s, lane) at the decision."""
    nominal: Command
    """u_nom, the planner's command."""
    faults: tuple[str, ...]
    """Faults active at this decision."""
    faulty: Command
    """The command after fault injection (u_nom when no fault changed it)."""
    decision: Decision | None
    """The monitor's decision on `faulty`; None when no monitor runs."""
    executed: Command
    """The command held over the decision period."""
    gap: float
    """Distance to the nearest vehicle at the decision, m (inf: none)."""
    ttc: float
    """Time-to-collision at the decision, s (inf: not closing on anyone)."""
    road_margin: float
    """Distance from the footprint to the nearer road edge at the decision, m."""
    visited: tuple[str, ...]
    """Checkpoints visited once the command was held."""
    violations: tuple[str, ...]
    """Mission components rejecting once the command was held."""
    cause: str | None
    """Why the episode ended during this step; None: it goes on."""

    @property
    def rejected(self) -> bool:
        """The monitor rejected the (faulty) command."""
        return self.decision is not None and not self.decision.accepted

    @property
    def fallback(self) -> bool:
        """A fallback command was executed instead of the judged one."""
        return self.rejected and self.executed != self.faulty

    def to_json(self) -> dict[str, Any]:
        """The trace line's object (strict JSON: no NaN or infinity)."""
        x, y, heading, speed, lane = self.ego
        d = self.decision
        monitor: dict[str, Any] | None = None
        if d is not None:
            v = d.violation
            monitor = {
                "accepted": d.accepted,
                "reason": d.reason,
                "violation": None if v is None else v.predicate,
                "region": None if v is None else v.region,
                "k": None if v is None else v.step,
                "margin": None if v is None else _number(v.margin),
            }
        return {
            "step": self.step,
            "time": self.time,
            "ego": {"x": x, "y": y, "heading": heading, "speed": speed, "lane": lane},
            "nominal": _command(self.nominal),
            "fault": {"active": bool(self.faults), "names": list(self.faults)},
            "faulty": _command(self.faulty),
            "monitor": monitor,
            "executed": _command(self.executed),
            "progress": {
                "visited": list(self.visited),
                "violations": list(self.violations),
                "cause": self.cause,
            },
            "margins": {
                "gap": _number(self.gap),
                "ttc": _number(self.ttc),
                "road_margin": _number(self.road_margin),
            },
        }


class TraceWriter:
    """Appends `StepRecord`s to a JSONL file, one flushed line each, so a crash loses nothing."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: IO[str] = self.path.open("w", encoding="utf-8", newline="\n")

    def write(self, record: StepRecord) -> None:
        """Write one line and flush it to the OS."""
        line = json.dumps(record.to_json(), ensure_ascii=False, allow_nan=False)
        self._file.write(line + "\n")
        self._file.flush()

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def __enter__(self) -> TraceWriter:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
