"""A campaign's grid: which rollouts it runs, each named by a `RolloutKey`.

The default grid is the method's paper's (Section V): seeds 0–2, the three
shipped layouts, the three fault types in their persistent and partial
variants, and two traffic densities, so 108 faulted rollouts per method. On
top of that baseline comparison, the ablation method (``rtaa``) runs the same
faulted grid at every horizon of ``horizons`` (the horizon ablation), and
fault-free at every horizon (the false-rejection analysis).

**Densities.** ``nominal`` is the spec's own traffic; ``dense`` doubles both
the vehicle count and highway-env's ``vehicles_density``, so the same stretch
of road ahead of the ego holds twice the vehicles (highway-env spaces new
vehicles by 1 / density).

**Fault schedules.** A spec's schedules are classified by their faults: the
type is the faults' kind (checkpoint, restricted, infeasibility; "mixed" when
they differ) and the duration "persistent" when any fault is, else "partial".
The grid takes every schedule whose type and duration it selects, so a user's
own specs need no naming convention.

A campaign file (TOML, read with the standard library) sets any field of
`Campaign` by name, e.g. ``seeds = [0, 1]`` or ``methods = ["none", "rtaa"]``;
the command line overrides it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rtaa.bench.methods import METHODS
from rtaa.errors import CampaignError
from rtaa.model.reachable import DEFAULT_TRAFFIC, TRAFFIC_MODELS
from rtaa.spec.compile import check_text
from rtaa.spec.diagnostics import DiagnosticSeverity, render
from rtaa.spec.mission import FaultSchedule, Mission

__all__ = [
    "DENSITIES",
    "SHIPPED_LAYOUTS",
    "Campaign",
    "RolloutKey",
    "SpecSource",
    "load_campaign",
    "schedule_class",
    "with_density",
]

SHIPPED_LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
"""The paper's three checkpoint layouts, shipped in ``specs/``."""

SPECS_DIR = Path(__file__).resolve().parents[2] / "specs"

DENSITIES: dict[str, float] = {"nominal": 1.0, "dense": 2.0}
"""Traffic density name → factor on the spec's vehicle count and vehicles_density."""

FAULT_TYPES = ("checkpoint", "restricted", "infeasibility")
DURATIONS = ("persistent", "partial")


@dataclass(frozen=True)
class SpecSource:
    """A mission file as a campaign carries it: its name and its text (so a worker on
    another machine compiles it without the file)."""

    path: str
    """The file as the user named it."""
    text: str
    """Its source."""

    @property
    def name(self) -> str:
        """The file's name without its directory: what records and ``campaign.json`` call
        it (a campaign's specs never share one; where the file was read is the machine's,
        not the result's)."""
        return Path(self.path).name

    @property
    def digest(self) -> str:
        """A short hash of the source: part of every rollout's identity."""
        return hashlib.sha256(self.text.encode()).hexdigest()[:12]

    def mission(self) -> Mission:
        """The compiled mission; CampaignError with `rtaa check`'s errors when it has some."""
        result = check_text(self.text, self.path, fallback_kinds=None)  # methods choose
        if result.mission is None or not result.ok:
            errors = [d for d in result.diagnostics if d.severity is DiagnosticSeverity.ERROR]
            raise CampaignError(render(errors, result.source).rstrip())
        return result.mission


@dataclass(frozen=True, order=True)
class RolloutKey:
    """One rollout of a campaign: what to run, fully."""

    method: str
    """A registered method's name (`rtaa.bench.methods.METHODS`)."""
    spec: str
    """The mission file (as the campaign names it)."""
    schedule: str | None
    """The fault schedule's name; None: fault-free."""
    density: str
    """A `DENSITIES` name."""
    seed: int
    """The episode seed (traffic, fault onset)."""
    horizon: int | None
    """H for the predicting monitor; None: the spec's own."""
    planner: str = "rule"
    """The registered planner issuing the commands (`rtaa.sim.planner.PLANNERS`)."""

    @property
    def id(self) -> str:
        """A unique, readable name: the record's key in ``rollouts.jsonl`` (the planner
        named only when it is not the rule planner)."""
        h = "H=spec" if self.horizon is None else f"H={self.horizon}"
        parts = [self.method, Path(self.spec).stem, self.schedule or "fault-free",
                 self.density, f"seed={self.seed}", h]
        if self.planner != "rule":
            parts.insert(0, f"planner={self.planner}")
        return "/".join(parts)


def schedule_class(schedule: FaultSchedule) -> tuple[str, str]:
    """(fault type, duration) of a schedule; see the module docstring."""
    kinds = {f.kind.value for f in schedule.faults}
    kind = kinds.pop() if len(kinds) == 1 else "mixed"
    duration = "persistent" if any(f.duration is None for f in schedule.faults) else "partial"
    return kind, duration


def with_density(mission: Mission, density: str) -> Mission:
    """`mission` with its traffic scaled by the named density."""
    factor = DENSITIES[density]
    traffic = mission.traffic
    return dataclasses.replace(mission, traffic=dataclasses.replace(
        traffic, vehicles=round(traffic.vehicles * factor), density=traffic.density * factor))


def _unknown_method(name: str) -> str:
    return f"unknown method {name!r} (known: {', '.join(METHODS)})"


def _default_specs() -> tuple[str, ...]:
    return tuple(str(SPECS_DIR / f"{name}.mission") for name in SHIPPED_LAYOUTS)


@dataclass(frozen=True)
class Campaign:
    """The grid and how to run it. Every field has the paper's default."""

    specs: tuple[str, ...] = dataclasses.field(default_factory=_default_specs)
    """Mission files."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Episode seeds."""
    methods: tuple[str, ...] = tuple(METHODS)
    """Registered method names, in table order."""
    densities: tuple[str, ...] = tuple(DENSITIES)
    """Traffic densities (`DENSITIES`)."""
    faults: tuple[str, ...] = FAULT_TYPES
    """Fault types whose schedules run ("mixed" for schedules of several kinds)."""
    durations: tuple[str, ...] = DURATIONS
    """Fault durations whose schedules run."""
    horizons: tuple[int, ...] = (1, 2, 4, 6, 8)
    """H of the horizon ablation and the false-rejection runs (empty: neither runs)."""
    ablation: str = "rtaa"
    """The method the horizon ablation and the false-rejection runs use."""
    planners: tuple[str, ...] = ("rule",)
    """The command sources (`rtaa.sim.planner.PLANNERS`): every rollout runs once per planner."""
    traffic: str = DEFAULT_TRAFFIC
    """Traffic model of the predicting monitors (and their fallbacks)."""
    onset: tuple[float, float] = (0.0, 2.0)
    """Randomized fault onset: a delay drawn per rollout from [lo, hi] s after a fault's
    activation formula first holds."""

    def __post_init__(self) -> None:
        problems = [_unknown_method(name) for name in self.methods if name not in METHODS]
        problems += [f"unknown density {d!r} (known: {', '.join(DENSITIES)})"
                    for d in self.densities if d not in DENSITIES]
        problems += [f"unknown traffic model {self.traffic!r} (known: "
                     f"{', '.join(sorted(TRAFFIC_MODELS))})"] * (self.traffic not in TRAFFIC_MODELS)
        problems += [f"horizon must be ≥ 1, found {h}" for h in self.horizons if h < 1]
        problems += [f"unknown duration {d!r} (known: {', '.join(DURATIONS)})"
                     for d in self.durations if d not in DURATIONS]
        problems += [f"the seed {s} is negative" for s in self.seeds if s < 0]
        from rtaa.sim.planner import PLANNERS  # the simulator's registry, read when needed

        problems += [f"unknown planner {p!r} (known: {', '.join(sorted(PLANNERS))})"
                     for p in self.planners if p not in PLANNERS]
        if self.horizons and self.ablation not in METHODS:
            problems.append(_unknown_method(self.ablation))
        stems = [Path(p).stem for p in self.specs]
        problems += [f"two specs are named {stem!r}: a rollout is named by its spec's file name"
                     for stem in sorted({s for s in stems if stems.count(s) > 1})]
        if not 0 <= self.onset[0] <= self.onset[1]:
            problems.append(f"onset must be 0 ≤ lo ≤ hi, found {self.onset}")
        if problems:
            raise CampaignError("; ".join(problems))

    def sources(self) -> list[SpecSource]:
        """The mission files, read; CampaignError for a file that cannot be read."""
        sources = []
        for path in self.specs:
            try:
                sources.append(SpecSource(path, Path(path).read_text(encoding="utf-8")))
            except (OSError, UnicodeDecodeError) as error:
                raise CampaignError(f"cannot read {path}: {error}") from None
        return sources

    def rollouts(self, sources: list[SpecSource] | None = None) -> list[RolloutKey]:
        """Every rollout of the grid, each once, in a fixed order: the baseline
        comparison, then the horizon ablation, then the fault-free runs."""
        keys: list[RolloutKey] = []
        for source in sources if sources is not None else self.sources():
            mission = source.mission()
            spec_h = mission.monitor.horizon
            faulted = [s.name for s in mission.schedules
                       if schedule_class(s)[0] in self.faults
                       and schedule_class(s)[1] in self.durations]
            cells = [(d, s, p) for p in self.planners for d in self.densities
                     for s in self.seeds]
            keys += [RolloutKey(m, source.path, sched, d, s, None, p)
                     for m in self.methods for sched in faulted for d, s, p in cells]
            if not self.horizons:
                continue
            horizons = [None if h == spec_h else h for h in self.horizons]
            keys += [RolloutKey(self.ablation, source.path, sched, d, s, h, p)
                     for h in horizons for sched in faulted for d, s, p in cells]
            keys += [RolloutKey(self.ablation, source.path, None, d, s, h, p)
                     for h in horizons for d, s, p in cells]
        return list(dict.fromkeys(keys))  # the ablation repeats the baseline's H


def load_campaign(path: Path, **overrides: Any) -> Campaign:
    """A campaign from a TOML file, with `overrides` (None values ignored) on top."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise CampaignError(f"cannot read {path}: {error}") from None
    except tomllib.TOMLDecodeError as error:
        raise CampaignError(f"{path}: {error}") from None
    return campaign_from(data, str(path), **overrides)


def campaign_from(data: dict[str, Any], where: str, **overrides: Any) -> Campaign:
    """A campaign from a mapping of field names (a campaign file's table)."""
    known = {f.name for f in dataclasses.fields(Campaign)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise CampaignError(f"{where}: unknown campaign setting(s) {', '.join(unknown)} "
                            f"(known: {', '.join(sorted(known))})")
    values = {**data, **{k: v for k, v in overrides.items() if v is not None}}
    fields: dict[str, Any] = {}
    for name, value in values.items():
        fields[name] = tuple(value) if isinstance(value, list) else value
    if "specs" in data and "specs" not in overrides:  # relative to the campaign file
        base = Path(where).parent if where else Path()
        fields["specs"] = tuple(str(base / p) for p in fields["specs"])
    try:
        return Campaign(**fields)
    except TypeError as error:
        raise CampaignError(f"{where}: {error}") from None
