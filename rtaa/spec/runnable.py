"""What `rtaa check` must reject or flag so that a spec it accepts also runs
and means what its author thinks.

- E-RANGE: the monitor's step (the world's decision period), or the step of a
  planning fallback (any but ``conservative``, which holds one command per
  period), is not a whole number of simulation frames; the world holds
  commands for whole frames.
- E-CONFLICT: the vehicle starts inside a restricted region (the mission would
  fail at its first frame).
- W-START: the start speed is far above the speed limit.
- W-VACUOUS: ``eventually within t`` or ``whenever … within t`` with a bound
  shorter than one frame (only the first, or the trigger's, frame counts).
- W-INERT: a fault whose activation can never hold in the mission (a window
  beyond the road, ``active when false``, a lane the road does not have, a
  time beyond the budget), or holds only once its target is passed or its
  deadline is over, when a fault on that target can change nothing.

Each is decided from the compiled `Mission` by the sound three-valued
evaluation of `rtaa.spec.lint.truth_in`: a warning is given only when certain.
"""

from __future__ import annotations

from collections.abc import Iterator

from rtaa.spec import ast
from rtaa.spec.dot import describe
from rtaa.spec.formula import EventuallyP, Sample, WheneverP
from rtaa.spec.frames import frame_count
from rtaa.spec.limits import frame_findings
from rtaa.spec.lint import Finding, truth_in
from rtaa.spec.mission import FaultKind, FaultSpec, Mission
from rtaa.spec.predicates import in_restricted

__all__ = ["MAX_PREDICTED_FRAMES", "OVERSPEED", "fault_spans", "runnable"]

OVERSPEED = 1.2
"""A start speed above this many times the speed limit draws W-START."""

MAX_PREDICTED_FRAMES = 300
"""Most frames the monitor predicts per decision, horizon × step × frequency
(the shipped specs predict 60; H = 20 at 1 s and 15 Hz is 300). The compiled
prediction kernel grows with it: 20,000 frames did not compile in minutes."""


def runnable(mission: Mission) -> tuple[Finding, ...]:
    """Every finding of this module about `mission`, in the order listed above."""
    return (
        *_frames(mission),
        *_fallback_step(mission),
        *_start(mission),
        *_short_windows(mission),
        *_inert_faults(mission),
    )


def fault_spans(tree: ast.SpecFile) -> dict[str, ast.Span]:
    """Where each fault was written, by subject ``fault SCHEDULE.NAME``, so the
    compiler can place findings about faults."""
    return {
        f"fault {d.name.name}.{f.name.name}": f.name.span
        for d in tree.declarations
        if isinstance(d, ast.FaultSchedule)
        for f in d.faults
    }


def _frames(mission: Mission) -> Iterator[Finding]:
    periods = {"monitor.step": mission.monitor.step}
    whole = True
    for f in frame_findings(mission.simulation.frequency, periods):
        whole = False
        yield Finding("E-RANGE", f.setting, f.message, f.hint)
    monitor, frequency = mission.monitor, mission.simulation.frequency
    predicted = monitor.horizon * round(monitor.step * frequency)
    if whole and predicted > MAX_PREDICTED_FRAMES:
        yield Finding(
            "E-RANGE", "monitor",
            f"the monitor predicts {predicted} frames per decision (horizon {monitor.horizon}"
            f" × {monitor.step:g} s × {frequency:g} Hz); at most {MAX_PREDICTED_FRAMES}",
            "shorten the horizon or the step, or lower the frequency",
        )


def _fallback_step(mission: Mission) -> Iterator[Finding]:
    """A planning fallback (any but ``conservative``) holds each step for whole frames,
    as the world does (to the tolerance the fallback itself applies: the compiled
    default is the whole number of frames nearest 0.2 s, a float)."""
    fallback, frequency = mission.fallback, mission.simulation.frequency
    frames = fallback.step * frequency
    whole = round(frames) >= 1 and abs(frames - round(frames)) <= 1e-6
    if fallback.kind == "conservative" or whole:
        return
    below = max(1, int(frames))
    choices = " or ".join(f"{n / frequency:.6g} s" for n in sorted({below, below + 1}))
    yield Finding(
        "E-RANGE", "fallback.step",
        f"fallback step {fallback.step:g} s is not a whole number of frames at {frequency:g} Hz"
        f" ({frames:.6g} frames)",
        f"a planning fallback holds each step for whole frames of 1/{frequency:g} s: try {choices}",
    )


def _start(mission: Mission) -> Iterator[Finding]:
    start, road = mission.start, mission.road
    here = Sample(0.0, start.position, start.lane, start.lane * road.lane_width, start.speed)
    for r in mission.restricted:
        if in_restricted(r, road, mission.vehicle).holds(here):
            yield Finding(
                "E-CONFLICT", "start",
                f"the vehicle starts inside restricted {r.name} (lane {start.lane} at "
                f"{start.position:g} m; {r.name} closes lanes {r.lanes[0]}..{r.lanes[1]} "
                f"from {r.start:g} m to {r.end:g} m)",
                "start on another lane or outside the region: the mission fails at once",
            )
    if start.speed > OVERSPEED * road.speed_limit:
        yield Finding(
            "W-START", "start.speed",
            f"the start speed {start.speed:g} m/s is far above the speed limit "
            f"{road.speed_limit:g} m/s",
            "the planner slows to the limit at once; start at or below it",
        )


def _short_windows(mission: Mission) -> Iterator[Finding]:
    f = mission.simulation.frequency
    for rule in mission.rules:
        p = rule.pattern
        within = p.within if isinstance(p, EventuallyP | WheneverP) else None
        if within is None or frame_count(within, f) > 0:
            continue
        where = "the first frame" if isinstance(p, EventuallyP) else "the trigger's own frame"
        yield Finding(
            "W-VACUOUS", f"rule {rule.name}",
            f"rule {rule.name}: 'within {within:g} s' is shorter than one frame "
            f"(1/{f:g} s), so only {where} counts",
            "time is counted in whole frames; give a bound of at least one frame",
        )


def _inert_faults(mission: Mission) -> Iterator[Finding]:
    for schedule in mission.schedules:
        for fault in schedule.faults:
            why = _inert(mission, fault)
            if why is not None:
                yield Finding(
                    "W-INERT", f"fault {schedule.name}.{fault.name}",
                    f"fault {fault.name} (schedule {schedule.name}) {why}",
                    "move its 'active when' window to where it can act",
                )


def _inert(mission: Mission, fault: FaultSpec) -> str | None:
    """Why `fault` can never act, or None when it may."""
    when = f"`{describe(fault.activation)}`"
    if truth_in(mission, fault.activation) is False:
        return f"can never fire: {when} is false everywhere on this mission"
    end, deadline = _target_window(mission, fault)
    if end is None:
        return None
    x0 = min(mission.start.position, end)
    narrow = {"position": (x0, end)}
    if deadline is not None:
        narrow["time"] = (0.0, deadline)
    if truth_in(mission, fault.activation, **narrow) is False:
        return (f"fires only after its target {fault.target} is passed: {when} is false "
                f"before {end:g} m" + ("" if deadline is None else f" and {deadline:g} s"))
    return None


def _target_window(mission: Mission, fault: FaultSpec) -> tuple[float | None, float | None]:
    """(end of the target's stretch, its deadline) while a fault on it can act."""
    if fault.kind is FaultKind.CHECKPOINT and fault.target is not None:
        c = next((c for c in mission.checkpoints if c.name == fault.target), None)
        return (None, None) if c is None else (c.end, c.deadline)
    if fault.kind is FaultKind.RESTRICTED and fault.target is not None:
        r = next((r for r in mission.restricted if r.name == fault.target), None)
        return (None, None) if r is None else (r.end, None)
    return None, None
