"""ORCA (van den Berg et al. 2011, "Reciprocal n-body collision avoidance") as a monitor.

No maintained ORCA package installs cleanly here, so the method is written
out: the velocity obstacle truncated at the time horizon τ, the vector u from
the relative velocity to the VO's boundary, the permitted half-plane
{v : (v − (v_A + ½u))·n ≥ 0} per neighbour (n the boundary's outward normal),
and the 2-D linear program over the half-planes that picks the velocity
closest to the preferred one within a speed disc; when the half-planes have
no common point, the paper's 3-D linear program picks the velocity that
violates them least (largest distance minimised). The construction and the
linear programs follow the paper and the reference RVO2 library's
`Agent::computeNewVelocity`.

Vehicles are not discs. ORCA runs in coordinates scaled along x by
s = width / length, where the Minkowski sum of two footprints (half extents
length × width) becomes a square of half side `width`; the disc of radius
√2·width circumscribes it, so in road coordinates the collision region is an
ellipse with semi-axes √2·(length, width) = 7.1 m × 2.8 m for highway-env's
cars: it covers every bumper-to-bumper contact and leaves a vehicle one lane
(4 m) over outside. The scaling also makes the objective value lateral
deviations 1/s = 2.5 times more than longitudinal ones, so ORCA prefers to
adjust speed rather than to swerve.

The adapter (`OrcaMonitor`, ``"orca"``): the preferred velocity is the
nominal command's (target speed along +x, the tracking law's lateral speed
toward the target lane); the other vehicles' velocities come from the input;
the ORCA velocity becomes a command adjustment (target speed: its x component
clipped to [0, speed limit]; target lane: the nominal one while ORCA keeps at
least half of the preferred lateral speed toward it, else the current lane
unless ORCA's lateral speed clearly (by ≥ `lateral_threshold`) exceeds the one
that keeps the current lane, toward a neighbour). The command is accepted
iff the adjustment leaves it unchanged; otherwise the monitor rejects with the
adjusted command as its `Decision.replacement`, which the assurance loop runs
(ORCA corrects the command itself; no fallback runs). On non-finite input it
rejects without a replacement (the loop then runs the emergency law).

The other vehicles (highway-env's IDM/MOBIL) do not run ORCA; the paper's
reciprocal share (`responsibility` ½) is still the default, and 1 makes the
ego take all of each avoidance.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rtaa.errors import ConfigError
from rtaa.model.command import Command
from rtaa.model.state import MonitorInput, input_is_finite
from rtaa.model.tracking import TrackingGains
from rtaa.monitor.base import Decision, Monitor, Violation, register_monitor
from rtaa.monitor.validate import reject_malformed
from rtaa.spec.mission import Mission

__all__ = ["HalfPlane", "OrcaMonitor", "OrcaSettings", "orca_half_plane", "orca_velocity"]

Vector = tuple[float, float]
_EPSILON = 1e-5  # RVO2's RVO_EPSILON: parallel lines and degenerate determinants


def _det(a: Vector, b: Vector) -> float:
    return a[0] * b[1] - a[1] * b[0]


def _dot(a: Vector, b: Vector) -> float:
    return a[0] * b[0] + a[1] * b[1]


def _along(point: Vector, direction: Vector, t: float) -> Vector:
    return (point[0] + t * direction[0], point[1] + t * direction[1])


@dataclass(frozen=True)
class HalfPlane:
    """ORCA's permitted velocities {v : (v − point)·normal ≥ 0}.

    Its boundary is the line through `point` along the unit `direction`; the
    permitted side is on the line's left, so normal = direction rotated by +90°.
    """

    point: Vector
    direction: Vector

    @property
    def normal(self) -> Vector:
        """Unit normal pointing into the permitted side."""
        return (-self.direction[1], self.direction[0])

    def distance(self, velocity: Vector) -> float:
        """Signed distance of `velocity` from the boundary; ≥ 0 when permitted."""
        return _det(self.direction, (velocity[0] - self.point[0], velocity[1] - self.point[1]))


def orca_half_plane(
    position: Vector,
    velocity: Vector,
    radius: float,
    time_horizon: float,
    time_step: float,
    own_velocity: Vector,
    responsibility: float = 0.5,
) -> HalfPlane:
    """The half-plane ORCA_{A|B} for agent A, from B's position and velocity relative to A.

    `position` = p_B − p_A, `velocity` = v_A − v_B, `radius` = r_A + r_B,
    `own_velocity` = v_A. The VO is the cone of relative velocities that collide
    within `time_horizon` (truncated by the disc of radius r/τ around p/τ);
    u is the smallest change of the relative velocity onto its boundary and
    the half-plane passes through v_A + responsibility·u with normal n = u/|u|
    (the boundary's outward normal). Already overlapping agents (|p| ≤ r) get the
    half-plane that separates them within `time_step`.
    """
    distance_sq, radius_sq = _dot(position, position), radius * radius
    if distance_sq > radius_sq:
        w = (velocity[0] - position[0] / time_horizon, velocity[1] - position[1] / time_horizon)
        w_length_sq, along_axis = _dot(w, w), _dot(w, position)
        if along_axis < 0 and along_axis * along_axis > radius_sq * w_length_sq:
            # Nearest boundary point lies on the cut-off circle.
            direction, u = _onto_circle(w, radius / time_horizon)
        else:
            # ... on one of the two legs of the cone.
            leg = math.sqrt(distance_sq - radius_sq)
            px, py = position
            if _det(position, w) > 0:
                direction = ((px * leg - py * radius) / distance_sq,
                             (px * radius + py * leg) / distance_sq)
            else:
                direction = (-(px * leg + py * radius) / distance_sq,
                             -(-px * radius + py * leg) / distance_sq)
            projection = _dot(velocity, direction)
            u = (projection * direction[0] - velocity[0], projection * direction[1] - velocity[1])
    else:
        w = (velocity[0] - position[0] / time_step, velocity[1] - position[1] / time_step)
        direction, u = _onto_circle(w, radius / time_step)
    point = (own_velocity[0] + responsibility * u[0], own_velocity[1] + responsibility * u[1])
    return HalfPlane(point, direction)


def _onto_circle(w: Vector, circle_radius: float) -> tuple[Vector, Vector]:
    length = math.hypot(*w)
    # At the circle's centre every direction is nearest: push along −x (brake).
    unit = (-1.0, 0.0) if length == 0.0 else (w[0] / length, w[1] / length)
    u = ((circle_radius - length) * unit[0], (circle_radius - length) * unit[1])
    return (unit[1], -unit[0]), u


def orca_velocity(
    half_planes: Sequence[HalfPlane], preferred: Vector, max_speed: float
) -> tuple[Vector, bool]:
    """(velocity, feasible): the velocity in all half-planes and |v| ≤ max_speed closest to
    `preferred`; when none exists (feasible False), the one minimising the largest violation."""
    velocity, failed = _program_2(half_planes, max_speed, preferred, False)
    if failed == len(half_planes):
        return velocity, True
    return _program_3(half_planes, failed, max_speed, velocity), False


def _program_1(
    lines: Sequence[HalfPlane], index: int, radius: float, target: Vector, direction_opt: bool
) -> Vector | None:
    """Optimum on line `index` subject to lines[:index] and the disc; None if infeasible."""
    line = lines[index]
    along = _dot(line.point, line.direction)
    discriminant = along * along + radius * radius - _dot(line.point, line.point)
    if discriminant < 0:
        return None
    root = math.sqrt(discriminant)
    t_left, t_right = -along - root, -along + root
    for other in lines[:index]:
        denominator = _det(line.direction, other.direction)
        offset = (line.point[0] - other.point[0], line.point[1] - other.point[1])
        numerator = _det(other.direction, offset)
        if abs(denominator) <= _EPSILON:
            if numerator < 0:
                return None
            continue
        t = numerator / denominator
        if denominator >= 0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
        if t_left > t_right:
            return None
    if direction_opt:
        t = t_right if _dot(target, line.direction) > 0 else t_left
    else:
        offset = (target[0] - line.point[0], target[1] - line.point[1])
        t = min(max(_dot(line.direction, offset), t_left), t_right)
    return _along(line.point, line.direction, t)


def _program_2(
    lines: Sequence[HalfPlane], radius: float, target: Vector, direction_opt: bool
) -> tuple[Vector, int]:
    """Incremental 2-D LP: (optimum, number of lines satisfied before the first failure)."""
    norm = math.hypot(*target)
    if direction_opt:
        result = (target[0] * radius, target[1] * radius)
    elif norm > radius:
        result = (target[0] / norm * radius, target[1] / norm * radius)
    else:
        result = target
    for index, line in enumerate(lines):
        if line.distance(result) < 0:
            moved = _program_1(lines, index, radius, target, direction_opt)
            if moved is None:
                return result, index
            result = moved
    return result, len(lines)


def _program_3(
    lines: Sequence[HalfPlane], begin: int, radius: float, result: Vector
) -> Vector:
    """The 3-D LP of the paper: minimise the largest violation, from line `begin` on."""
    violation = 0.0
    for index in range(begin, len(lines)):
        line = lines[index]
        if -line.distance(result) <= violation:
            continue
        projected = []
        for other in lines[:index]:
            determinant = _det(line.direction, other.direction)
            if abs(determinant) <= _EPSILON:
                if _dot(line.direction, other.direction) > 0:
                    continue  # same direction: `line` alone binds
                point = ((line.point[0] + other.point[0]) / 2, (line.point[1] + other.point[1]) / 2)
            else:
                offset = (line.point[0] - other.point[0], line.point[1] - other.point[1])
                point = _along(line.point, line.direction,
                               _det(other.direction, offset) / determinant)
            dx, dy = other.direction[0] - line.direction[0], other.direction[1] - line.direction[1]
            length = math.hypot(dx, dy)
            projected.append(HalfPlane(point, (dx / length, dy / length)))
        candidate, satisfied = _program_2(projected, radius, line.normal, True)
        # In exact arithmetic this LP always succeeds; on round-off keep the last result.
        if satisfied == len(projected):
            result = candidate
        violation = -line.distance(result)
    return result


@dataclass(frozen=True)
class OrcaSettings:
    """Parameters of the ORCA adapter."""

    time_horizon: float | None = None
    """τ, s: collisions within τ are avoided; None: max(platform.ttc, 2 s)."""
    responsibility: float = 0.5
    """Share of each avoidance the ego takes: ½ reciprocal (the paper), 1 all of it."""
    lateral_threshold: float = 1.0
    """Lateral speed that counts as clearly moving to a neighbouring lane, m/s."""
    neighbour_distance: float | None = None
    """Vehicles farther than this (centre to centre, m) are ignored;
    None: 2·τ·speed_limit + 2·length, the closing distance of two vehicles at the limit."""
    speed_tolerance: float = 1e-6
    """Target-speed change below which the command counts as unchanged, m/s."""

    def __post_init__(self) -> None:
        if self.time_horizon is not None and not self.time_horizon > 0:
            raise ConfigError(f"ORCA time horizon must be positive, found {self.time_horizon} s")
        if not 0 < self.responsibility <= 1:
            raise ConfigError(f"responsibility must be in (0, 1], found {self.responsibility}")
        if not self.lateral_threshold > 0:
            raise ConfigError(f"lateral_threshold must be positive, found {self.lateral_threshold}")


@register_monitor("orca")
class OrcaMonitor(Monitor):
    """ORCA trajectory-safety adapter: accept u_nom iff ORCA leaves its command unchanged.

    Options (keyword arguments of `make_monitor`): the fields of `OrcaSettings`.
    """

    def __init__(self, mission: Mission, **settings: float):
        super().__init__(mission)
        self.settings = OrcaSettings(**settings)
        car, limit = mission.vehicle, mission.road.speed_limit
        horizon = self.settings.time_horizon
        self.time_horizon = max(mission.platform.ttc, 2.0) if horizon is None else horizon
        """τ, s."""
        self.scale = car.width / car.length
        """s: x is multiplied by it before ORCA runs."""
        self.radius = math.sqrt(2) * car.width
        """Combined radius of two vehicles in scaled coordinates, m."""
        default_reach = 2 * self.time_horizon * limit + 2 * car.length
        reach = self.settings.neighbour_distance
        self.neighbour_distance = default_reach if reach is None else reach
        """Vehicles beyond it are ignored, m."""
        self._tau_lateral = TrackingGains().tau_lateral

    def decide(self, inp: MonitorInput, u_nom: Command) -> Decision:
        """Accept u_nom iff the ORCA-safe velocity maps back onto the same command."""
        if (malformed := reject_malformed(inp, u_nom, self.mission)) is not None:
            return malformed
        start = time.perf_counter()
        if not (input_is_finite(inp) and u_nom.is_finite()):
            violation = Violation("input", "input", 0, -math.inf)
            return Decision(False, u_nom, violation, elapsed=time.perf_counter() - start)
        preferred = self._preferred_velocity(inp, u_nom)
        planes = self.half_planes(inp)
        scaled = orca_velocity(planes, self._scaled(preferred), self._disc(inp, preferred))[0]
        velocity = (scaled[0] / self.scale, scaled[1])
        adjusted = self._adjusted(inp, u_nom, preferred, velocity)
        if abs(adjusted.target_speed - u_nom.target_speed) <= self.settings.speed_tolerance:
            # Undo the round-off of scaling x there and back.
            adjusted = Command(adjusted.target_lane, u_nom.target_speed)
        if adjusted == u_nom:
            return Decision(True, u_nom, elapsed=time.perf_counter() - start)
        violation = self._violation(planes, preferred, u_nom, adjusted)
        return Decision(
            False, u_nom, violation, elapsed=time.perf_counter() - start, replacement=adjusted
        )

    def half_planes(self, inp: MonitorInput) -> list[HalfPlane]:
        """ORCA's half-planes for the ego at `inp` (scaled coordinates), nearest vehicle first."""
        others = inp.others
        dx, dy = others.x - inp.x, others.y - inp.y
        near = np.flatnonzero(np.hypot(dx, dy) <= self.neighbour_distance)
        near = near[np.argsort(np.hypot(dx[near], dy[near]), kind="stable")]
        own = self._scaled((inp.speed * math.cos(inp.heading), inp.speed * math.sin(inp.heading)))
        step = self.mission.monitor.step
        planes = []
        for i in near:
            theirs = self._scaled((others.vx[i], others.speed[i] * math.sin(others.heading[i])))
            position = (self.scale * float(dx[i]), float(dy[i]))
            relative = (own[0] - theirs[0], own[1] - theirs[1])
            planes.append(orca_half_plane(position, relative, self.radius, self.time_horizon,
                                          step, own, self.settings.responsibility))
        return planes

    def _scaled(self, velocity: Vector) -> Vector:
        return (self.scale * float(velocity[0]), float(velocity[1]))

    def _preferred_velocity(self, inp: MonitorInput, u_nom: Command) -> Vector:
        """(target speed, the tracking law's lateral speed toward the target lane), m/s."""
        return (u_nom.target_speed, self._lateral_speed(inp, u_nom.target_lane))

    def _lateral_speed(self, inp: MonitorInput, lane: int) -> float:
        """The tracking law's lateral speed toward `lane`'s centre, m/s."""
        lateral = -(inp.y - self.mission.road.lane_center(lane)) / self._tau_lateral
        reach = abs(inp.speed) * math.sin(math.pi / 4)  # heading reference is clipped to ±π/4
        return min(max(lateral, -reach), reach)

    def _disc(self, inp: MonitorInput, preferred: Vector) -> float:
        """The LP's speed disc (scaled m/s): the fastest of preferred, current and limit speed,
        plus the lateral speed of a full lane change."""
        fastest = max(abs(preferred[0]), abs(inp.speed), self.mission.road.speed_limit)
        return math.hypot(self.scale * fastest, abs(preferred[1])) + (
            self.mission.road.lane_width / self._tau_lateral
        )

    def _adjusted(
        self, inp: MonitorInput, u_nom: Command, preferred: Vector, velocity: Vector
    ) -> Command:
        road = self.mission.road
        speed = min(max(velocity[0], 0.0), road.speed_limit)
        side = int(np.sign(u_nom.target_lane - inp.lane))
        lateral = velocity[1]
        if side != 0 and side * lateral >= 0.5 * side * preferred[1]:
            lane = u_nom.target_lane  # ORCA keeps at least half of the lane change
        else:
            # Against keeping the current lane: does ORCA clearly push to a neighbour?
            drift = lateral - self._lateral_speed(inp, inp.lane)
            lane = inp.lane
            if abs(drift) >= self.settings.lateral_threshold:
                lane += 1 if drift > 0 else -1
        return Command(min(max(lane, 0), road.lanes - 1), speed)

    def _violation(
        self, planes: list[HalfPlane], preferred: Vector, u_nom: Command, adjusted: Command
    ) -> Violation:
        """Why u_nom was adjusted: a half-plane its preferred velocity violates ("orca",
        margin in scaled m/s), the speed limit, or a target lane off the road."""
        worst = min((plane.distance(self._scaled(preferred)) for plane in planes), default=0.0)
        if worst < 0:
            return Violation("orca", "S_p", 0, worst)
        if adjusted.target_speed != u_nom.target_speed:
            margin = self.mission.road.speed_limit - u_nom.target_speed
            return Violation("speed_limit", "S_p", 0, margin if margin < 0 else u_nom.target_speed)
        return Violation("road_margin", "S_p", 0, -abs(u_nom.target_lane - adjusted.target_lane))
