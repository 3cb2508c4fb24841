"""The documented fuel model, on CasADi expressions.

rate(v, a) = idle + per_metre·v + drag·v³ + accel·v·max(a, 0)   (L/s, v ≥ 0)

It mirrors `rtaa.spec.mission.VehicleParams.fuel_rate` (same formula, same
default constants); rtaa.model may not import rtaa.spec, so the constants are
passed in as a `FuelModel` (build one with ``FuelModel(params.fuel_idle, ...)``).
The model integrates it frame by frame with the speed at the start of the frame
and the acceleration the bicycle applies during it (after speed limiting).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from rtaa.errors import ConfigError

__all__ = ["FuelModel"]


@dataclass(frozen=True)
class FuelModel:
    """Constants of the fuel model (defaults: `VehicleParams`'s)."""

    idle: float = 2.5e-4
    """Fuel rate at standstill, L/s."""
    per_metre: float = 2.5e-5
    """Fuel per metre travelled (rolling resistance), L/m."""
    drag: float = 4.0e-8
    """Aerodynamic term: fuel per metre per (m/s)², L·s²/m³."""
    accel: float = 8.0e-5
    """Fuel per unit of positive specific power v·a, L·s²/m²."""

    def __post_init__(self) -> None:
        for name in ("idle", "per_metre", "drag", "accel"):
            value = getattr(self, name)
            if not value >= 0:
                raise ConfigError(f"fuel constant {name} must be ≥ 0, found {value}")

    def rate(self, speed: ca.SX, acceleration: ca.SX) -> ca.SX:
        """Fuel consumption rate, L/s, at `speed` (m/s) and `acceleration` (m/s²)."""
        v = ca.fmax(speed, 0.0)
        return (
            self.idle
            + self.per_metre * v
            + self.drag * v**3
            + self.accel * v * ca.fmax(acceleration, 0.0)
        )
