"""Building CasADi Functions once: shared models and compiled kernels.

The monitor's kernels and the MPC fallback's solvers are built here, so the two
predict with one model per mission (`model_config`, `shared_model`).

Each process builds a kernel once (an in-memory cache keyed by its structure);
compiled to C, the shared library is also kept on disk
(`rtaa.model.codegen.compile_function`), so the next process loads it at once.
`compiled_library` also gives the library's thin call path (`rtaa.model.direct`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca

from rtaa.model.bicycle import BicycleParams
from rtaa.model.codegen import Library, compile_function, compile_library
from rtaa.model.fuel import FuelModel
from rtaa.model.vehicle import ModelConfig, VehicleModel

__all__ = ["compiled", "compiled_library", "model_config", "shared_model"]


def model_config(mission: Any) -> ModelConfig:
    """The vehicle model of `mission`'s world: its frame rate, decision period, lane
    width and lanes, vehicle length and fuel constants.

    `mission` is a compiled `rtaa.spec.mission.Mission`; it is read by attribute
    (simulation, monitor, road, vehicle), since the model's room does not import
    the spec.
    """
    car = mission.vehicle
    return ModelConfig.from_simulation(
        mission.simulation.frequency,
        mission.monitor.step,
        lane_width=mission.road.lane_width,
        lanes=mission.road.lanes,
        bicycle=BicycleParams(length=car.length),
        fuel=FuelModel.of(car),
    )


_MODELS: dict[ModelConfig, VehicleModel] = {}


def shared_model(config: ModelConfig) -> VehicleModel:
    """One `VehicleModel` per configuration, built on first request."""
    model = _MODELS.get(config)
    if model is None:
        model = _MODELS[config] = VehicleModel(config)
    return model


_FUNCTIONS: dict[tuple[object, ...], ca.Function] = {}


def compiled(
    key: tuple[object, ...], build: Callable[[], ca.Function], jit: bool
) -> ca.Function:
    """The Function `build()` makes, built once per `key` (and `jit`); with `jit`,
    compiled to C and loaded (from the disk cache when it was built before)."""
    function = _FUNCTIONS.get((*key, jit))
    if function is None:
        function = build()
        if jit:
            function = compile_function(function)
        _FUNCTIONS[(*key, jit)] = function
    return function


_LIBRARIES: dict[tuple[object, ...], Library] = {}


def compiled_library(key: tuple[object, ...], build: Callable[[], ca.Function]) -> Library:
    """The Function `build()` makes compiled to C with its thin call path
    (`rtaa.model.codegen.compile_library`), built once per `key`."""
    library = _LIBRARIES.get(key)
    if library is None:
        library = _LIBRARIES[key] = compile_library(build())
    return library
