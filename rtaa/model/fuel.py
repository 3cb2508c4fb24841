"""The documented fuel model, on CasADi expressions.

rate(v, a) = idle + per_metre·v + drag·v³ + accel·v·max(a, 0)   (L/s, v ≥ 0)

It mirrors `rtaa.spec.mission.VehicleParams.fuel_rate` (same formula). The
constants have one definition, `VehicleParams`'s defaults; rtaa.model may not
import rtaa.spec, so they are passed in as a `FuelModel` (build one with
``FuelModel(params.fuel_idle, params.fuel_per_metre, params.fuel_drag,
params.fuel_accel)``, as `rtaa.model.compiled.model_config` does).
The model integrates it frame by frame with the speed at the start of the frame
and the acceleration the bicycle applies during it (after speed limiting).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca

from rtaa.errors import ConfigError

__all__ = ["FuelModel"]


@dataclass(frozen=True)
class FuelModel:
    """Constants of the fuel model (a mission's `VehicleParams`; no defaults here)."""

    idle: float
    """Fuel rate at standstill, L/s."""
    per_metre: float
    """Fuel per metre travelled (rolling resistance), L/m."""
    drag: float
    """Aerodynamic term: fuel per metre per (m/s)², L·s²/m³."""
    accel: float
    """Fuel per unit of positive specific power v·a, L·s²/m²."""

    def __post_init__(self) -> None:
        for name in ("idle", "per_metre", "drag", "accel"):
            value = getattr(self, name)
            if not value >= 0:
                raise ConfigError(f"fuel constant {name} must be ≥ 0, found {value}")

    @classmethod
    def of(cls, vehicle: Any) -> FuelModel:
        """The constants of `vehicle`, a `rtaa.spec.mission.VehicleParams` (read by
        attribute: the model's room does not import the spec)."""
        return cls(vehicle.fuel_idle, vehicle.fuel_per_metre, vehicle.fuel_drag, vehicle.fuel_accel)

    def rate(
        self, speed: Any, acceleration: Any, fmax: Callable[[Any, Any], Any] = ca.fmax
    ) -> Any:
        """Fuel consumption rate, L/s, at `speed` (m/s) and `acceleration` (m/s²).

        `fmax` is the backend's maximum: ``ca.fmax`` for CasADi expressions (the
        default), ``np.maximum`` for arrays (`rtaa.model.reference`).
        """
        v = fmax(speed, 0.0)
        return (
            self.idle
            + self.per_metre * v
            + self.drag * v**3
            + self.accel * v * fmax(acceleration, 0.0)
        )
