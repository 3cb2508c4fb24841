"""Episode traces: one JSON line per decision, written and flushed as it happens.

A line is `StepRecord.to_json()`: the decision instant (time, ego state,
platform margins), the three commands of the pipeline (the planner's nominal
command, the command after fault injection, the command executed after the
monitor), the monitor's decision, and the mission progress once the command
has been held. Infinite values (no vehicle ahead: TTC; no vehicle at all: gap)
are written as ``null`` so every line is strict JSON.

Every line carries ``"emergency"`` (the emergency law ran), and a line of a
rejection a ``"fallback"`` object: what the assurance loop did about it
(`rtaa.assurance.AssuredStep`) — the fallback's registered ``kind``
("replacement" when the monitor's own correction ran), ``status`` ("ok" or
"emergency"), ``cause`` (why the emergency law ran), ``solve_ms``,
``iterations``, ``cost``, ``verified`` (the plan passed the monitor's
S_p ∩ S_m check: true / false / null when not checked), ``plan`` (the executed
plan's [lane, speed] per step, null when a command was held) and
``successors`` (the verification's predicted successors [x, y, speed] under
the executed plan, null when not verified).

Schema 2 (`SCHEMA`). The first line is a header, not a decision: the schema
version, the spec's file and the SHA-256 of its text, the mission's name and
the run's settings (`trace_header`). Every decision line carries ``"input"``,
the monitor's full input at that decision in a compact form (`encode_input`:
ego, held command, other vehicles as rows, progress and the automaton state
z_t, and the judged command ``u``), so `rtaa replay` can judge it again.
Schema 1 (no header, no inputs) is what rtaa wrote before.

Reproducibility. ``solve_ms`` is a wall-clock time, so two runs of the same
episode differ in it; everything else is byte-for-byte reproducible.
`TIMING_KEYS` names the timing keys, and `without_timings` removes them from a
line: traces are compared (the determinism tests do) without them.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from rtaa.assurance import AssuredStep
from rtaa.model.command import Command, CommandPlan
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import Decision
from rtaa.spec.automaton import MissionState

__all__ = [
    "SCHEMA",
    "TIMING_KEYS",
    "StepRecord",
    "TraceWriter",
    "decision_json",
    "decode_input",
    "encode_input",
    "trace_header",
    "without_timings",
]

SCHEMA = 2
"""The trace format's version, written in its header line."""

_RUN_KEYS = ("schedule", "seed", "steps", "monitor", "horizon", "planner", "traffic",
             "fallback", "deadline")  # fmt: skip

TIMING_KEYS = frozenset({"solve_ms"})
"""Keys of a trace line (at any depth) whose values are wall-clock timings."""


def without_timings(line: Any) -> Any:
    """A trace line (or any JSON value) with every `TIMING_KEYS` entry removed."""
    if isinstance(line, dict):
        return {k: without_timings(v) for k, v in line.items() if k not in TIMING_KEYS}
    if isinstance(line, list):
        return [without_timings(v) for v in line]
    return line


def _number(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _command(command: Command) -> dict[str, Any]:
    return {"lane": command.target_lane, "speed": _number(command.target_speed)}


def _exact(value: float) -> float | str:
    """A float as JSON keeps it: itself when finite, else "inf", "-inf" or "nan"."""
    return value if math.isfinite(value) else str(value)


def _float(value: float | str) -> float:
    return float(value)


def trace_header(spec_file: str, spec_text: str, mission: str, settings: Any) -> dict[str, Any]:
    """The header line of a trace: schema, spec file and SHA-256, mission, run settings
    (the fields of `rtaa.sim.runner.RunSettings`; None: the spec's or the default)."""
    run = {key: getattr(settings, key, None) for key in _RUN_KEYS}
    schedule = run["schedule"]
    run["schedule"] = getattr(schedule, "name", schedule)
    if isinstance(run["deadline"], float):
        run["deadline"] = _exact(run["deadline"])
    digest = hashlib.sha256(spec_text.encode("utf-8")).hexdigest()
    return {"rtaa_trace": SCHEMA, "spec": {"file": spec_file, "sha256": digest},
            "mission": mission, "run": run}  # fmt: skip


def encode_input(inp: MonitorInput, judged: Command) -> dict[str, Any]:
    """The monitor's input and the judged command in a compact, exact JSON form."""
    others = inp.others
    rows = [
        [_exact(float(v)) for v in (x, y, vx, speed, heading)] + [int(lane)]
        for x, y, vx, speed, heading, lane in zip(
            others.x, others.y, others.vx, others.speed, others.heading, others.lane, strict=True
        )
    ]
    z = inp.mission_state
    state = None
    if isinstance(z, MissionState):
        state = {"locations": list(z.locations), "registers": [_exact(r) for r in z.registers]}
    return {
        "t": _exact(inp.time),
        "fuel": _exact(inp.fuel),
        "ego": [_exact(v) for v in (inp.x, inp.y, inp.heading, inp.speed)] + [inp.lane],
        "held": [inp.target_lane, _exact(inp.target_speed)],
        "others": rows,
        "visited": sorted(inp.visited),
        "goal": inp.goal_reached,
        "z": state,
        "u": [judged.target_lane, _exact(judged.target_speed)],
    }


def decode_input(data: dict[str, Any]) -> tuple[MonitorInput, Command]:
    """`encode_input` read back: the very input and command that were judged."""
    x, y, heading, speed, lane = data["ego"]
    rows = [(*map(_float, row[:5]), int(row[5])) for row in data["others"]]
    z = data["z"]
    state = None if z is None else MissionState(
        tuple(int(v) for v in z["locations"]), tuple(_float(r) for r in z["registers"]))
    inp = MonitorInput(
        time=_float(data["t"]), fuel=_float(data["fuel"]), x=_float(x), y=_float(y),
        heading=_float(heading), speed=_float(speed), lane=int(lane),
        target_lane=int(data["held"][0]), target_speed=_float(data["held"][1]),
        others=OtherVehicles.from_rows(rows),  # type: ignore[arg-type]
        visited=frozenset(data["visited"]), goal_reached=bool(data["goal"]), mission_state=state,
    )  # fmt: skip
    lane_u, speed_u = data["u"]
    return inp, Command(int(lane_u), _float(speed_u))


def decision_json(d: Decision | None) -> dict[str, Any] | None:
    """The ``"monitor"`` object of a trace line."""
    if d is None:
        return None
    v = d.violation
    return {
        "accepted": d.accepted,
        "reason": d.reason,
        "violation": None if v is None else v.predicate,
        "region": None if v is None else v.region,
        "k": None if v is None else v.step,
        "margin": None if v is None else _number(v.margin),
    }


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
    assurance: AssuredStep | None = None
    """What the assurance loop did at this decision; None when no loop ran."""
    inp: MonitorInput | None = None
    """The monitor's input at this decision (written as ``"input"``); None: not kept."""

    @property
    def rejected(self) -> bool:
        """The monitor rejected the (faulty) command."""
        return self.decision is not None and not self.decision.accepted

    @property
    def fallback(self) -> bool:
        """A fallback command was executed instead of the judged one."""
        return self.rejected and self.executed != self.faulty

    @property
    def emergency(self) -> bool:
        """The emergency law ran at this decision."""
        return self.assurance is not None and self.assurance.emergency

    def to_json(self) -> dict[str, Any]:
        """The trace line's object (strict JSON: no NaN or infinity)."""
        x, y, heading, speed, lane = self.ego
        monitor = decision_json(self.decision)
        line: dict[str, Any] = {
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
            "emergency": self.emergency,
        }
        if self.rejected and self.assurance is not None:
            line["fallback"] = _fallback(self.assurance)
        if self.inp is not None:
            line["input"] = encode_input(self.inp, self.faulty)
        return line


def _fallback(step: AssuredStep) -> dict[str, Any]:
    """The ``"fallback"`` object of a rejection's line."""
    result = step.fallback
    executed = step.executed
    plan = None
    if isinstance(executed, CommandPlan):
        plan = [[c.target_lane, _number(c.target_speed)] for c in executed.commands]
    successors = None
    if step.verified and step.verification is not None and step.verification.successors is not None:
        rows = step.verification.successors[:, [0, 1, 3]].tolist()
        successors = [[_number(v) for v in row] for row in rows]
    return {
        "kind": "replacement" if step.source == "replacement" else step.kind,
        "status": "emergency" if step.emergency else "ok",
        "cause": step.cause,
        "solve_ms": None if math.isnan(step.solve_time) else step.solve_time * 1e3,
        "iterations": None if result is None else result.iterations,
        "cost": None if result is None else _number(result.cost),
        "verified": step.verified,
        "plan": plan,
        "successors": successors,
    }


class TraceWriter:
    """Appends `StepRecord`s to a JSONL file, one flushed line each, so a crash loses nothing."""

    def __init__(self, path: str | Path, header: dict[str, Any] | None = None) -> None:
        """Open `path`; `header` (`trace_header`), when given, is its first line."""
        self.path = Path(path)
        self._file: IO[str] = self.path.open("w", encoding="utf-8", newline="\n")
        if header is not None:
            self._file.write(json.dumps(header, ensure_ascii=False, allow_nan=False) + "\n")
            self._file.flush()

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
