"""Can the lateral moves a checkpoint needs be done before its window is passed?

The time bound of `rtaa.spec.feasibility` says when a checkpoint can be reached
at the earliest; it does not say whether the vehicle can still be in the
checkpoint's lane while its position is inside the window. That is geometry:
moving laterally by Δy takes at least τ = Δy · lane_change_time / lane_width
(a lane width per `lane_change_time` at best), and during τ the vehicle drives
forward at least as far as it does braking at full strength from its start
speed v₀ (deceleration b = `max_braking`):

    d_min(τ) = v₀·τ − b·τ²/2   for τ < v₀/b,   v₀²/(2b) once stopped.

Position never decreases, so if x₀ + d_min(τ) > end for a checkpoint whose lane
lies Δy away from the start lane, no drive visits it: E-INFEASIBLE. The bound
is sound and loose: it lets a stopped vehicle change lanes, ignores that
lateral speed is bounded by speed itself, and starts the lateral move at once.
Acceleration limits only make the vehicle later, never earlier, so they do not
enter a bound on how early the window closes. `docs/physics.md` has the
derivation.
"""

from __future__ import annotations

from collections.abc import Iterator

from rtaa.spec.lint import Finding
from rtaa.spec.mission import Mission
from rtaa.spec.visits import lane_band

__all__ = ["lateral_findings", "least_travel"]


def least_travel(speed: float, braking: float, duration: float) -> float:
    """The least distance, m, driven in `duration` s from `speed` m/s braking at
    `braking` m/s² (and standing once stopped)."""
    if duration <= 0.0 or speed <= 0.0:
        return 0.0
    if braking <= 0.0:
        return speed * duration
    stop = speed / braking
    if duration >= stop:
        return speed * speed / (2.0 * braking)
    return speed * duration - braking * duration * duration / 2.0


def lateral_findings(mission: Mission) -> Iterator[Finding]:
    """E-INFEASIBLE for each checkpoint whose lane cannot be reached before the
    vehicle, braking at full strength from the start, is past its window."""
    road, start, vehicle = mission.road, mission.start, mission.vehicle
    seconds_per_metre = max(vehicle.lane_change_time, 0.0) / road.lane_width
    y0 = start.lane * road.lane_width
    for c in mission.checkpoints:
        if start.position > c.end:
            continue  # already passed: the time bound reports it
        low, high = lane_band(road, c.lane, c.lane)
        lateral = max(low - y0, y0 - high, 0.0)
        if lateral == 0.0:
            continue
        duration = lateral * seconds_per_metre
        travel = least_travel(start.speed, vehicle.max_braking, duration)
        if start.position + travel <= c.end:
            continue
        lanes = abs(c.lane - start.lane)
        yield Finding(
            "E-INFEASIBLE", f"checkpoint {c.name}",
            f"checkpoint {c.name} (lane {c.lane}, {c.start:g}–{c.end:g} m) cannot be reached "
            f"in its lane before it is passed: {lanes} lane change(s) from lane {start.lane} "
            f"take ≥ {duration:.2f} s, in which the vehicle drives ≥ {travel:.1f} m from "
            f"{start.position:g} m even braking at {vehicle.max_braking:g} m/s² from "
            f"{start.speed:g} m/s, past {c.end:g} m",
            "start slower, nearer the checkpoint's lane, or move the checkpoint further on",
        )
