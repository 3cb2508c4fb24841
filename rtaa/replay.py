"""`rtaa replay`: judge every recorded decision of a trace again, with other settings.

A trace of schema 2 (`rtaa.sim.trace`) holds, per decision, the monitor's full
input and the command it judged. Replay rebuilds the recorded run's monitor
from the header (the spec, checked against its SHA-256; the monitor's name, H
and traffic model), lets `--monitor`, `--horizon` and `--traffic` replace any of
them, and judges each recorded input in order with a fresh monitor, without
simulating. With the recorded settings every decision comes out as recorded.

What replay answers is "what would this monitor have said at these states":
the states are the recorded run's. A run with other settings would have
executed other commands after its first differing decision and reached other
states from there on.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rtaa.errors import ConfigError, ReplayError, TraceUnreadable, UnknownName
from rtaa.model.command import Command
from rtaa.model.state import MonitorInput
from rtaa.monitor.base import Decision, Monitor, Violation, monitor_for, registered
from rtaa.sim.trace import SCHEMA, decision_json, decode_input
from rtaa.spec.compile import check_file
from rtaa.spec.mission import Mission

__all__ = [
    "Change",
    "ReplayResult",
    "Settings",
    "check_options",
    "read_trace",
    "replay",
]


@dataclass(frozen=True)
class Settings:
    """What judges the decisions: a monitor, its horizon H and its traffic model."""

    monitor: str
    horizon: int
    traffic: str | None
    """None: the monitor's default (or it predicts no traffic)."""

    def describe(self) -> str:
        """``monitor rtaa, H 4, traffic rss``."""
        return f"monitor {self.monitor}, H {self.horizon}, traffic {self.traffic or 'default'}"


@dataclass(frozen=True)
class Change:
    """A decision that comes out differently."""

    step: int
    time: float
    recorded: dict[str, Any] | None
    """The recorded ``"monitor"`` object (None: no monitor ran)."""
    replayed: dict[str, Any]
    """The replayed decision in the same form."""


@dataclass(frozen=True)
class ReplayResult:
    """Every decision judged again, and what changed."""

    mission: str
    recorded: Settings
    replayed: Settings
    decisions: int
    rejections_before: int
    rejections_after: int
    changes: tuple[Change, ...]
    decisions_after: tuple[dict[str, Any], ...] = ()
    """Every replayed decision, in order (the ``"monitor"`` objects)."""

    def report(self) -> str:
        """What ``rtaa replay`` prints."""
        lines = [
            f"mission {self.mission}: {self.decisions} decisions",
            f"  recorded with {self.recorded.describe()}",
            f"  replayed with {self.replayed.describe()}",
        ]
        for c in self.changes:
            before = _verdict(c.recorded)
            after = _verdict(c.replayed)
            lines.append(f"step {c.step} (t {c.time:g} s): {before} -> {after}")
        rejected = sum(_rejects(c.replayed) and not _rejects(c.recorded) for c in self.changes)
        accepted = sum(_rejects(c.recorded) and not _rejects(c.replayed) for c in self.changes)
        lines.append(
            f"rejections: {self.rejections_before} recorded, {self.rejections_after} replayed; "
            f"{len(self.changes)} decision(s) change: {rejected} now rejected, {accepted} now "
            f"accepted, {len(self.changes) - rejected - accepted} rejected for another reason"
        )
        return "\n".join(lines)


def _rejects(d: dict[str, Any] | None) -> bool:
    return d is not None and not d["accepted"]


def _verdict(d: dict[str, Any] | None) -> str:
    if d is None:
        return "not judged"
    if d["accepted"]:
        return "accepted"
    margin = "n/a" if d["margin"] is None else f"{d['margin']:+.3g}"
    return f"rejected: {d['violation']} ({d['region']}) at k={d['k']}, margin {margin}"


def check_options(monitor: str | None, horizon: int | None, traffic: str | None) -> None:
    """Refuse ``rtaa replay`` options that cannot be used, before a trace is read:
    `ConfigError` for a horizon outside 1 .. `MAX_HORIZON`, `UnknownName` for a traffic
    model or a monitor that is not there."""
    from rtaa.model.reachable import TRAFFIC_MODELS
    from rtaa.spec.limits import MAX_HORIZON

    if horizon is not None and not 1 <= horizon <= MAX_HORIZON:
        raise ConfigError(f"--horizon must be in 1 .. {MAX_HORIZON}, found {horizon}")
    if traffic is not None and traffic not in TRAFFIC_MODELS:
        raise UnknownName("traffic model", traffic, sorted(TRAFFIC_MODELS), "known")
    if monitor is not None and monitor not in registered():
        raise UnknownName("monitor", monitor, sorted(registered()))


def read_trace(path: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The header and the decision lines of a trace of schema `SCHEMA`."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise TraceUnreadable(f"{path}: cannot read the trace: {reason}") from None
    lines = []
    for number, raw in enumerate(text.splitlines(), 1):
        if not raw.strip():
            continue
        try:
            lines.append((number, json.loads(raw)))
        except json.JSONDecodeError as err:
            raise ReplayError(f"{path}:{number}:{err.colno}: not JSON: {err.msg}",
                              "a trace line is one JSON object (the last may be cut "
                              "short if the run was killed)") from None  # fmt: skip
    if not lines:
        raise ReplayError(f"{path}:1:1: the trace is empty")
    header = lines[0][1]
    if not isinstance(header, dict) or header.get("rtaa_trace") != SCHEMA:
        found = header.get("rtaa_trace") if isinstance(header, dict) else None
        raise ReplayError(
            f"{path}:1:1: not an rtaa trace of schema {SCHEMA} (found {found or 'no header'})",
            "record it again with 'rtaa run FILE --trace TRACE.jsonl' (traces written "
            "before schema 2 keep no monitor inputs)",
        )
    records = []
    for number, line in lines[1:]:
        if not isinstance(line, dict) or "input" not in line or "faulty" not in line:
            raise ReplayError(f"{path}:{number}:1: a decision line without its 'input'")
        records.append(line | {"_line": number})
    return header, records


def replay(
    path: Path,
    monitor: str | None = None,
    horizon: int | None = None,
    traffic: str | None = None,
    spec: Path | None = None,
) -> ReplayResult:
    """Judge every decision of the trace at `path` again; None keeps the recorded setting."""
    header, records = read_trace(path)
    mission = _mission(path, header, spec)
    run = header.get("run", {})
    recorded = Settings(run.get("monitor") or "none",
                        run.get("horizon") or mission.monitor.horizon, run.get("traffic"))
    replayed = Settings(monitor or recorded.monitor, horizon or recorded.horizon,
                        traffic if traffic is not None else recorded.traffic)  # fmt: skip
    judge = _monitor(mission, replayed)
    judge.reset()
    changes, after = [], []
    before_rejections = after_rejections = 0
    for line in records:
        try:
            inp, u = decode_input(line["input"])
        except (KeyError, TypeError, ValueError) as err:
            raise ReplayError(f"{path}:{line['_line']}:1: a malformed 'input': {err}") from None
        new = decision_json(_decide(judge, inp, u))
        assert new is not None
        after.append(new)
        old = line.get("monitor")
        before_rejections += old is not None and not old["accepted"]
        after_rejections += not new["accepted"]
        if old != new:
            changes.append(Change(int(line["step"]), float(line["time"]), old, new))
    return ReplayResult(mission.name, recorded, replayed, len(records), before_rejections,
                        after_rejections, tuple(changes), tuple(after))  # fmt: skip


def _mission(path: Path, header: dict[str, Any], spec: Path | None) -> Mission:
    """The recorded run's mission, from `spec` or the header's file, checked against the hash."""
    recorded = header.get("spec", {})
    file = spec or Path(recorded.get("file", ""))
    if spec is None and not file.is_file() and (path.parent / file.name).is_file():
        file = path.parent / file.name
    result = check_file(file)
    if result.mission is None or not result.ok or result.source is None:
        first = next((d for d in result.diagnostics if d.code.startswith("E-")), None)
        detail = f"{first.span}: {first.message}" if first else "it has errors"
        raise ReplayError(f"{path}:1:1: the trace's spec {file} cannot be used: {detail}",
                          "pass the spec it was recorded with: --spec FILE")  # fmt: skip
    digest = hashlib.sha256(result.source.encode("utf-8")).hexdigest()
    if digest != recorded.get("sha256"):
        raise ReplayError(
            f"{path}:1:1: {file} is not the spec the trace was recorded with "
            f"(SHA-256 {digest[:12]}…, recorded {str(recorded.get('sha256'))[:12]}…)",
            "pass the recorded version: --spec FILE",
        )
    name = header.get("mission")
    if name != result.mission.name:
        raise ReplayError(f"{path}:1:1: the trace is of mission {name!r}, "
                          f"{file} holds {result.mission.name!r}")  # fmt: skip
    return result.mission


def _monitor(mission: Mission, settings: Settings) -> Monitor:
    """The monitor as `rtaa.sim.runner.Episode` builds it (H overrides the spec's);
    `UnknownName` for a monitor that is not registered here."""
    return monitor_for(settings.monitor, mission, settings.horizon, settings.traffic)


def _decide(monitor: Monitor, inp: MonitorInput, u: Command) -> Decision:
    """`Monitor.decide` as the assurance loop calls it: a monitor that raises rejects."""
    try:
        return monitor.decide(inp, u)
    except Exception as error:  # the message `rtaa.assurance.AssuranceLoop` records
        violation = Violation(f"input: monitor raised {type(error).__name__}: {error}", "input",
                              0, math.nan)  # fmt: skip
        return Decision(False, u, violation)
