"""Building the monitor's CasADi Functions once: shared models, C code, an on-disk cache.

Compiling a kernel with the system C compiler takes seconds, so each process
builds it once (an in-memory cache keyed by its structure) and keeps the shared
library on disk under the hash of its source (`_cache_directory`): the next
process — a campaign worker, the next test run — loads it at once.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

import casadi as ca

from rtaa.model.bicycle import BicycleParams
from rtaa.model.fuel import FuelModel
from rtaa.model.vehicle import ModelConfig, VehicleModel
from rtaa.spec.mission import Mission

__all__ = ["compiled", "model_config", "shared_model"]

# Options of the generated C. -O2 evaluates the kernel 15 % faster than -O1
# (bench/monitor_cost.py). CasADi's helpers (casadi_sq, casadi_fmax, ...) are
# global functions of the shared library, so under -fPIC every use is a call
# through the PLT; -fno-semantic-interposition lets the compiler inline them.
# Never -ffast-math: a NaN must propagate (a NaN gap counts as a violation).
_COMPILER_FLAGS = ["-O3", "-fno-semantic-interposition"]

# casadi_fmax / casadi_fmin call libm's fmax / fmin, which a compiler inlines only
# under -ffinite-math-only. These are the same functions, inline: the other operand
# when one is NaN (and x86-64 glibc's choice between two zeros of either sign).
_INLINE_MIN_MAX = (
    ("return fmax(x, y);", "return (x > y || y != y) ? x : y;"),
    ("return fmin(x, y);", "return (x < y || y != y) ? x : y;"),
)


def model_config(mission: Mission) -> ModelConfig:
    """The vehicle model of `mission`'s world: its frame rate, decision period, lane
    width and lanes, vehicle length and fuel constants."""
    car = mission.vehicle
    return ModelConfig.from_simulation(
        mission.simulation.frequency,
        mission.monitor.step,
        lane_width=mission.road.lane_width,
        lanes=mission.road.lanes,
        bicycle=BicycleParams(length=car.length),
        fuel=FuelModel(car.fuel_idle, car.fuel_per_metre, car.fuel_drag, car.fuel_accel),
    )


_MODELS: dict[ModelConfig, VehicleModel] = {}


def shared_model(config: ModelConfig) -> VehicleModel:
    """One `VehicleModel` per configuration, built on first request."""
    model = _MODELS.get(config)
    if model is None:
        model = _MODELS[config] = VehicleModel(config)
    return model


def _cache_directory() -> Path | None:
    """Where compiled kernels are kept between processes; None when caching is off.

    ``RTAA_CACHE`` names the directory ("" turns caching off); by default it is
    ``$XDG_CACHE_HOME/rtaa`` (``~/.cache/rtaa``).
    """
    configured = os.environ.get("RTAA_CACHE")
    if configured == "":
        return None
    if configured:
        return Path(configured)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rtaa"


def _generate(function: ca.Function, directory: str) -> Path:
    """`function` as one C file in `directory`, with min and max inline."""
    generator = ca.CodeGenerator(f"{function.name()}.c")
    generator.add(function)
    source = Path(generator.generate(directory + os.sep))
    text = source.read_text()
    for call, inline in _INLINE_MIN_MAX:
        text = text.replace(call, inline)
    source.write_text(text)
    return source


def _compile(function: ca.Function) -> ca.Function:
    """`function` as generated C built by the system compiler, then loaded.

    Building takes seconds, so the library is kept in the cache directory under
    the hash of its source: the next process (a campaign worker, the next test
    run) loads it at once. Without a usable cache it is built in a temporary
    directory, as rtaa.model does.
    """
    name = function.name()
    with tempfile.TemporaryDirectory(prefix="rtaa_monitor_") as directory:
        source = _generate(function, directory)
        cache = _cache_directory()
        if cache is not None:
            digest = hashlib.sha256(source.read_bytes() + " ".join(_COMPILER_FLAGS).encode())
            library = cache / f"{name}-{digest.hexdigest()[:20]}.so"
            try:
                if not library.exists():
                    cache.mkdir(parents=True, exist_ok=True)
                    partial = Path(directory) / library.name
                    compiler = os.environ.get("CC", "cc")
                    subprocess.run(
                        [compiler, *_COMPILER_FLAGS, "-fPIC", "-shared", str(source),
                         "-o", str(partial), "-lm"],
                        check=True, capture_output=True,
                    )
                    # Atomic, so that concurrent workers never load a half-written file.
                    staged = library.with_name(f"{library.name}.{os.getpid()}.tmp")
                    shutil.move(partial, staged)
                    os.replace(staged, library)
                return ca.external(name, str(library))
            except (OSError, subprocess.CalledProcessError, RuntimeError):
                pass  # an unwritable cache or a missing compiler: build as below
        importer = ca.Importer(str(source), "shell", {"flags": _COMPILER_FLAGS})
        return ca.external(name, importer)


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
            function = _compile(function)
        _FUNCTIONS[(*key, jit)] = function
    return function
