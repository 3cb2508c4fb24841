"""Units of the mission language and their conversion to SI.

A quantity is converted exactly and rounded once: its value, read as the
decimal literal it was written as, times the unit's exact factor, to the
nearest double (`to_si`). So ``7 km/h`` is the double nearest 35/18 m/s and
``0.12 min`` is 7.2 s exactly, where the float products 7 × (1/3.6) and 0.12 × 60
land one ulp off.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

__all__ = ["DIMENSIONS", "UNITS", "Unit", "example", "to_si", "units_of"]


@dataclass(frozen=True)
class Unit:
    """A unit: its dimension and the factor that converts it to SI."""

    symbol: str
    dimension: str
    exact_factor: Fraction
    """The factor to SI, exactly (1 km/h is 5/18 m/s)."""

    @property
    def factor(self) -> float:
        """`exact_factor` as the nearest double."""
        return float(self.exact_factor)


UNITS: dict[str, Unit] = {
    u.symbol: u
    for u in (
        Unit("m", "length", Fraction(1)),
        Unit("km", "length", Fraction(1000)),
        Unit("ms", "time", Fraction(1, 1000)),
        Unit("s", "time", Fraction(1)),
        Unit("min", "time", Fraction(60)),
        Unit("m/s", "speed", Fraction(1)),
        Unit("km/h", "speed", Fraction(1000, 3600)),
        Unit("L", "fuel", Fraction(1)),
        Unit("m/s2", "acceleration", Fraction(1)),
        Unit("Hz", "frequency", Fraction(1)),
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


def to_si(value: float, unit: Unit) -> float | None:
    """`value` in `unit` converted to SI, correctly rounded; None when the exact
    result lies beyond the largest double (``1e308 km``)."""
    if value == 0 or unit.exact_factor == 1:
        return float(value)
    try:
        return float(Fraction(repr(float(value))) * unit.exact_factor)
    except OverflowError:
        return None
