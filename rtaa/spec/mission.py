"""The compiled mission: typed, in SI units, what every later stage reads.

`rtaa.spec.compile` builds a `Mission` from a checked AST; nothing after that
looks at source text again. Every dataclass checks its own invariants in
``__post_init__`` so a `Mission` built by hand (tests, `rtaa.testing`) is held
to the same rules as one compiled from a file.

Units: lengths in m, times in s, speeds in m/s, accelerations in m/s², fuel
in L. Lane 0 is the leftmost lane, as in highway-env; lateral position ``y``
grows to the right, lane ``i`` is centred at ``y = i * lane_width``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from rtaa.errors import ConfigError, UnknownName
from rtaa.spec.formula import PatternSpec, StateFormula

__all__ = [
    "MAX_FALLBACK_DEADLINE",
    "Budget",
    "Checkpoint",
    "FallbackSettings",
    "FaultKind",
    "FaultSchedule",
    "FaultSpec",
    "Goal",
    "Mission",
    "MonitorSettings",
    "PlatformLimits",
    "RestrictedRegion",
    "Road",
    "RuleSpec",
    "Severity",
    "SimulationSettings",
    "StartState",
    "Traffic",
    "VehicleParams",
]


MAX_FALLBACK_DEADLINE = 10.0
"""The largest fallback deadline a mission may set, s (a solver allowed longer is
no runtime fallback)."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


@dataclass(frozen=True)
class VehicleParams:
    """Physical constants of the ego vehicle and the documented fuel model.

    The defaults are highway-env's vehicle (5 m × 2 m) and the constants the
    static feasibility bound relies on; see docs/language.md, "Physics".
    """

    length: float = 5.0
    """Vehicle length, m (highway-env `Vehicle.LENGTH`)."""
    width: float = 2.0
    """Vehicle width, m (highway-env `Vehicle.WIDTH`)."""
    lane_change_time: float = 0.4
    """Lower bound on the time for the lane index to change by one, s: measured
    under highway-env's lane controller, one lane per command, 0.400 s at best
    over 5–40 m/s (tests/test_model_vs_highway_env.py)."""
    max_braking: float = 7.0
    """Largest braking deceleration the vehicle can achieve, m/s²."""
    fuel_idle: float = 2.5e-4
    """Fuel rate at standstill, L/s."""
    fuel_per_metre: float = 2.5e-5
    """Fuel per metre travelled (rolling resistance), L/m."""
    fuel_drag: float = 4.0e-8
    """Aerodynamic term: fuel per metre per (m/s)², L·s²/m³."""
    fuel_accel: float = 8.0e-5
    """Fuel per unit of positive specific power v·a, L·s²/m²."""

    def fuel_rate(self, speed: float, accel: float) -> float:
        """Fuel consumption rate, L/s, at `speed` (m/s) and `accel` (m/s²).

        rate = idle + per_metre·v + drag·v³ + accel_coef·v·max(a, 0)
        """
        v = max(speed, 0.0)
        return (
            self.fuel_idle
            + self.fuel_per_metre * v
            + self.fuel_drag * v**3
            + self.fuel_accel * v * max(accel, 0.0)
        )

    def fuel_per_distance(self, speed: float) -> float:
        """Fuel per metre, L/m, cruising at constant `speed` > 0."""
        return self.fuel_idle / speed + self.fuel_per_metre + self.fuel_drag * speed**2


@dataclass(frozen=True)
class Road:
    """A straight multi-lane road."""

    lanes: int
    """Number of lanes, ≥ 1; lane 0 is the leftmost."""
    length: float
    """Length of the road, m."""
    speed_limit: float
    """Speed limit, m/s."""
    lane_width: float = 4.0
    """Width of one lane, m (highway-env's default)."""

    def __post_init__(self) -> None:
        _require(self.lanes >= 1, f"road needs at least one lane, found {self.lanes}")
        _require(self.length > 0, f"road length must be positive, found {self.length} m")
        _require(self.speed_limit > 0, f"speed limit must be positive, found {self.speed_limit}")
        _require(self.lane_width > 0, f"lane width must be positive, found {self.lane_width}")

    def lane_center(self, lane: int) -> float:
        """Lateral position of a lane's centre line, m."""
        return lane * self.lane_width


@dataclass(frozen=True)
class Traffic:
    """Other vehicles: highway-env IDM/MOBIL vehicles."""

    vehicles: int = 0
    """Number of other vehicles, ≥ 0."""
    density: float = 1.0
    """highway-env's `vehicles_density`, > 0."""

    def __post_init__(self) -> None:
        _require(self.vehicles >= 0, f"vehicle count must be ≥ 0, found {self.vehicles}")
        _require(self.density > 0, f"density must be positive, found {self.density}")


@dataclass(frozen=True)
class StartState:
    """The ego vehicle's initial state."""

    lane: int
    position: float
    """Longitudinal position of the vehicle's centre, m."""
    speed: float
    """m/s."""


@dataclass(frozen=True)
class Checkpoint:
    """Be in `lane` at some instant while position ∈ [start, end], by `deadline`."""

    name: str
    lane: int
    start: float
    end: float
    deadline: float | None = None
    """Mission time by which the visit must happen, s; None: no deadline."""

    def __post_init__(self) -> None:
        _require(self.start <= self.end, f"checkpoint {self.name}: range is inverted")


@dataclass(frozen=True)
class RestrictedRegion:
    """The footprint must never overlap lanes [lanes[0], lanes[1]] while position ∈ [start, end]."""

    name: str
    lanes: tuple[int, int]
    start: float
    end: float

    def __post_init__(self) -> None:
        _require(self.lanes[0] <= self.lanes[1], f"restricted {self.name}: lanes inverted")
        _require(self.start <= self.end, f"restricted {self.name}: range is inverted")


@dataclass(frozen=True)
class Goal:
    """Reached when position enters [start, end] (on `lanes`, if given)."""

    start: float
    end: float = math.inf
    lanes: tuple[int, int] | None = None


@dataclass(frozen=True)
class Budget:
    """The mission fails when elapsed time exceeds `time` or fuel used exceeds `fuel`."""

    time: float | None = None
    """s; None: unbounded."""
    fuel: float | None = None
    """L; None: unbounded."""


@dataclass(frozen=True)
class PlatformLimits:
    """S_p: gap ≥ `gap`, TTC ≥ `ttc`, road margin ≥ `road_margin`."""

    gap: float = 0.0
    """Minimum distance to the nearest vehicle, m."""
    ttc: float = 0.0
    """Minimum time-to-collision to the vehicle ahead, s."""
    road_margin: float = 0.0
    """Minimum distance from the footprint to the road edge, m."""


@dataclass(frozen=True)
class MonitorSettings:
    """The successor-safe monitor checks successors k = 1..horizon, `step` apart."""

    horizon: int = 4
    step: float = 1.0
    """s."""

    def __post_init__(self) -> None:
        _require(self.horizon >= 1, f"monitor horizon must be ≥ 1, found {self.horizon}")
        _require(self.step > 0, f"monitor step must be positive, found {self.step}")


@dataclass(frozen=True)
class FallbackSettings:
    """The fallback controller: `kind` names a registered fallback."""

    kind: str = "mpc"
    """The registered fallback's name (`rtaa.fallback.FALLBACKS`)."""
    horizon: int = 15
    """N: steps a planning fallback plans."""
    step: float = 0.2
    """δ: the length of one planned step, s."""
    deadline: float = 0.02
    """Wall-clock time a fallback may take to solve, s; a later result is not run
    (the assurance loop runs the emergency law instead). At most 10 s."""

    def __post_init__(self) -> None:
        _require(self.horizon >= 1, f"fallback horizon must be ≥ 1, found {self.horizon}")
        _require(self.step > 0, f"fallback step must be positive, found {self.step}")
        _require(
            0 < self.deadline <= MAX_FALLBACK_DEADLINE,
            f"fallback deadline must be in (0, {MAX_FALLBACK_DEADLINE:g}] s, found {self.deadline}",
        )


@dataclass(frozen=True)
class SimulationSettings:
    """How the world is simulated: highway-env's simulation frequency.

    The decision period (how long a command is held) is `MonitorSettings.step`.
    """

    frequency: float = 15.0
    """Simulation frames per second, Hz."""

    def __post_init__(self) -> None:
        _require(
            self.frequency > 0, f"simulation frequency must be positive, found {self.frequency}"
        )


class FaultKind(StrEnum):
    """The fault taxonomy's three types."""

    CHECKPOINT = "checkpoint"
    RESTRICTED = "restricted"
    INFEASIBILITY = "infeasibility"


class Severity(StrEnum):
    """Fault severity levels."""

    MILD = "mild"
    MODERATE = "moderate"
    SEVERE = "severe"


@dataclass(frozen=True)
class FaultSpec:
    """F = (τ, a, d, s, h): one fault of a schedule."""

    name: str
    kind: FaultKind
    target: str | None
    """The checkpoint or restricted region it targets; None for infeasibility."""
    activation: StateFormula
    duration: float | None
    """Seconds the fault stays active once triggered; None: persistent."""
    severity: Severity
    hazard: str = ""


@dataclass(frozen=True)
class FaultSchedule:
    """A named list of faults for one mission."""

    name: str
    faults: tuple[FaultSpec, ...]


@dataclass(frozen=True)
class RuleSpec:
    """A compiled `rule NAME: PATTERN`."""

    name: str
    pattern: PatternSpec


@dataclass(frozen=True)
class Mission:
    """φ = (C, G, R, T) with everything a monitor, a world and a planner need."""

    name: str
    road: Road
    start: StartState
    goal: Goal
    description: str = ""
    traffic: Traffic = field(default_factory=Traffic)
    checkpoints: tuple[Checkpoint, ...] = ()
    restricted: tuple[RestrictedRegion, ...] = ()
    order: tuple[str, ...] = ()
    """Checkpoint names in the order they must be visited; () for any order."""
    budget: Budget = field(default_factory=Budget)
    platform: PlatformLimits = field(default_factory=PlatformLimits)
    monitor: MonitorSettings = field(default_factory=MonitorSettings)
    fallback: FallbackSettings = field(default_factory=FallbackSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    rules: tuple[RuleSpec, ...] = ()
    schedules: tuple[FaultSchedule, ...] = ()
    vehicle: VehicleParams = field(default_factory=VehicleParams)

    def __post_init__(self) -> None:
        names = [c.name for c in self.checkpoints]
        _require(len(set(names)) == len(names), "checkpoint names must be unique")
        for name in self.order:
            _require(name in names, f"order names unknown checkpoint {name!r}")

    def checkpoint(self, name: str) -> Checkpoint:
        """The checkpoint called `name` (`UnknownName`, a KeyError, if none)."""
        for c in self.checkpoints:
            if c.name == name:
                return c
        raise UnknownName("checkpoint", name, [c.name for c in self.checkpoints],
                          f"in mission {self.name}")  # fmt: skip

    def schedule(self, name: str) -> FaultSchedule:
        """The fault schedule called `name` (`UnknownName`, a KeyError, if none)."""
        for s in self.schedules:
            if s.name == name:
                return s
        raise UnknownName("fault schedule", name, [s.name for s in self.schedules],
                          f"in mission {self.name}")  # fmt: skip
