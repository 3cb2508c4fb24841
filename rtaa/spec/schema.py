"""What each block of the mission language allows: its settings and their kinds.

`rtaa.spec.semantics.read_block` reads a block against one of these tables, so a
setting that is not listed is an ``E-UNKNOWN`` diagnostic with a hint, and a
required one that is missing an ``E-MISSING``.
"""

from __future__ import annotations

from rtaa.spec.semantics import ACTIVE, COUNT, DURATION, LANE, LANES, NAME, STRETCH, TEXT, Field

__all__ = ["CHECKPOINT", "FALLBACK", "FALLBACK_KINDS", "FAULT", "RESTRICTED", "SECTIONS"]

SECTIONS: dict[str, dict[str, Field]] = {
    "road": {
        "lanes": Field(COUNT, required=True, positive=True, integer=True),
        "length": Field("length", required=True, positive=True),
        "speed_limit": Field("speed", required=True, positive=True),
        "lane_width": Field("length", positive=True),
    },
    "traffic": {
        "vehicles": Field(COUNT, integer=True),
        "density": Field(COUNT, positive=True),
    },
    "start": {
        "lane": Field(LANE, required=True),
        "position": Field("length"),
        "speed": Field("speed", required=True),
    },
    "goal": {STRETCH: Field(STRETCH, required=True), "lanes": Field(LANES), "lane": Field(LANES)},
    "budget": {"time": Field("time", positive=True), "fuel": Field("fuel", positive=True)},
    "platform": {
        "gap": Field(">=length"),
        "ttc": Field(">=time"),
        "road_margin": Field(">=length"),
    },
    "monitor": {
        "horizon": Field(COUNT, positive=True, integer=True),
        "step": Field("time", positive=True),
    },
    "simulation": {"frequency": Field("frequency", positive=True)},
}
CHECKPOINT = {
    "lane": Field(LANE, required=True),
    STRETCH: Field(STRETCH, required=True),
    "by": Field("time", positive=True),
}
RESTRICTED = {"lanes": Field(LANES), "lane": Field(LANES), STRETCH: Field(STRETCH, required=True)}
FALLBACK = {
    "horizon": Field(COUNT, positive=True, integer=True),
    "step": Field("time", positive=True),
    "deadline": Field("time", positive=True),
}
FALLBACK_KINDS = ("mpc", "conservative")
"""The fallback kinds rtaa ships. The spec room cannot see the fallback registry, so
the compiler checks a kind against these unless its caller passes the registry's
names (`rtaa check` and `rtaa run` pass `rtaa.fallback.FALLBACKS`)."""
FAULT = {
    "target": Field(NAME),
    ACTIVE: Field(ACTIVE, required=True),
    "duration": Field(DURATION, positive=True),
    "severity": Field(NAME, required=True),
    "hazard": Field(TEXT),
}
