"""Units of the mission language and their conversion to SI."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["DIMENSIONS", "UNITS", "Unit", "example", "units_of"]


@dataclass(frozen=True)
class Unit:
    """A unit: its dimension and the factor that converts it to SI."""

    symbol: str
    dimension: str
    factor: float


UNITS: dict[str, Unit] = {
    u.symbol: u
    for u in (
        Unit("m", "length", 1.0),
        Unit("km", "length", 1000.0),
        Unit("ms", "time", 1e-3),
        Unit("s", "time", 1.0),
        Unit("min", "time", 60.0),
        Unit("m/s", "speed", 1.0),
        Unit("km/h", "speed", 1.0 / 3.6),
        Unit("L", "fuel", 1.0),
        Unit("m/s2", "acceleration", 1.0),
        Unit("Hz", "frequency", 1.0),
    )
}
"""Every unit the language knows, by symbol."""

DIMENSIONS: dict[str, str] = {
    "length": "m",
    "time": "s",
    "speed": "m/s",
    "fuel": "L",
    "acceleration": "m/s2",
    "frequency": "Hz",
}
"""Each dimension with its SI unit."""


def units_of(dimension: str) -> list[str]:
    """The symbols of every unit of `dimension`."""
    return [u.symbol for u in UNITS.values() if u.dimension == dimension]


def example(value: float, dimension: str) -> str:
    """How to write `value` as a quantity of `dimension`, e.g. ``'300 m'``."""
    number = f"{value:g}"
    return f"{number} {DIMENSIONS[dimension]}"
