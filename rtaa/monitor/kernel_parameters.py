"""The admissibility kernel's parameter vector, by name.

The kernel (`rtaa.monitor.kernel`) takes the mission's geometry, limits and
traffic bounds as one parameter vector, so that one compiled Function serves
every mission of the same structure. Its entries are named here, as do-mpc
names a model's variables (``opt_x['_x', k]``): `KernelParameters` is one
frozen dataclass whose field i is entry i, holding floats when the vector is
filled (`KernelParameters.vector`) and the vector's CasADi elements when a
Function reads it (`KernelParameters.of`). Region atoms follow the scalars,
one `RegionRow` each.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

__all__ = ["AT", "OVERLAPS", "KernelParameters", "RegionRow"]

T = TypeVar("T")

AT, OVERLAPS = 0.0, 1.0
"""`RegionRow.kind`: an ``at`` region (lanes low..high) or an ``overlaps`` one (a y band)."""


@dataclass(frozen=True)
class KernelParameters(Generic[T]):
    """The scalar entries of the kernel's parameter vector, in its order."""

    length: T
    """The ego's length, m."""
    width: T
    """The ego's width, m."""
    lane_width: T
    """Width of a lane, m."""
    lanes: T
    """Lanes of the road."""
    gap: T
    """S_p's least gap (`rtaa.monitor.admissible.gap_limit`), m."""
    ttc: T
    """S_p's least time to collision, s."""
    road_margin: T
    """S_p's least margin to the road's edge, m."""
    speed_limit: T
    """The road's speed limit: the traffic's speed cap is the larger of it and a
    vehicle's speed, m/s."""
    max_acceleration: T
    """The traffic's largest acceleration, m/s²."""
    max_braking: T
    """The traffic's hardest braking, m/s²."""
    lateral_speed: T
    """The traffic's largest sideways speed in its reachable sets, m/s."""
    lateral_offset: T
    """The traffic's sideways reach at τ = 0, m."""
    bounded_time: T
    """How long the traffic bounds hold (inf: always), s."""
    exempts_followers: T
    """1 when followers in the ego's lane are exempt (they answer for their distance)."""
    safe_distance: T
    """1 when RSS's safe distance to leaders is checked."""
    response_time: T
    """ρ, the ego's RSS response time, s."""
    lateral_control_speed: T
    """The traffic's largest sideways speed for its course share
    (`TrafficBounds.lateral_control_speed`), m/s."""
    observed_ttc: T
    """1 when TTC is judged against the observed motion (`TrafficBounds.observed_ttc`)."""
    follower_distance: T
    """1 when followers must keep, and cut-ins leave, RSS's rear distance
    (`TrafficBounds.follower_distance`)."""
    traffic_response: T
    """ρ of the traffic as RSS's rear vehicle: one simulation frame, s."""

    @classmethod
    def size(cls) -> int:
        """Entries: the scalars before the region rows."""
        return len(dataclasses.fields(cls))

    @classmethod
    def of(cls, vector: Any) -> KernelParameters[Any]:
        """The named entries of a CasADi parameter vector (SX or MX): ``of(p).gap``
        is ``p[4]``."""
        return cls(*(vector[i] for i in range(cls.size())))

    def vector(self) -> list[T]:
        """The entries in the vector's order."""
        return [getattr(self, f.name) for f in dataclasses.fields(self)]


@dataclass(frozen=True)
class RegionRow(Generic[T]):
    """One region atom's entries of the parameter vector, after the scalars."""

    start: T
    """Where the region starts along the road, m."""
    end: T
    """Where it ends, m."""
    low: T
    """The lowest lane (``at``) or the band's lower y (``overlaps``, m)."""
    high: T
    """The highest lane (``at``) or the band's upper y (``overlaps``, m)."""
    kind: T
    """`AT` or `OVERLAPS`."""
    half_width: T
    """``overlaps``: half the ego's width, by which its box reaches into the band, m."""

    @classmethod
    def size(cls) -> int:
        """Entries per region atom."""
        return len(dataclasses.fields(cls))

    @classmethod
    def of(cls, vector: Any, offset: int) -> RegionRow[Any]:
        """The named entries of the row at `offset` of a CasADi vector."""
        return cls(*(vector[offset + i] for i in range(cls.size())))

    def vector(self) -> list[T]:
        """The entries in the vector's order."""
        return [getattr(self, f.name) for f in dataclasses.fields(self)]
