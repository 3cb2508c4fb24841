"""CasADi Functions as generated C, built with the system compiler and kept on disk.

`compile_function` generates C for a Function, builds a shared library with
``cc`` and loads it (`casadi.external`). Building takes seconds, so the library
is kept in a cache directory under the hash of its source and flags
(`cache_directory`): the next process — a campaign worker, the next test run —
loads it at once. Without a usable cache it is built in a temporary directory
that is removed once the library is loaded; nothing is written to the working
directory.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

__all__ = ["COMPILER_FLAGS", "cache_directory", "compile_function"]

# CasADi's helpers (casadi_sq, casadi_fmax, ...) are global functions of the
# shared library, so under -fPIC every use is a call through the PLT;
# -fno-semantic-interposition lets the compiler inline them.
# Never -ffast-math: a NaN must propagate (a NaN gap counts as a violation).
COMPILER_FLAGS = ("-O3", "-fno-semantic-interposition")
"""Options of the generated C (measured in bench/monitor_cost.py: -O3 with the
interposition flag evaluates the monitor kernel ≈ 35 % faster than -O3 alone)."""

# casadi_fmax / casadi_fmin call libm's fmax / fmin, which a compiler inlines only
# under -ffinite-math-only. These are the same functions, inline: the other operand
# when one is NaN (and x86-64 glibc's choice between two zeros of either sign).
_INLINE_MIN_MAX = (
    ("return fmax(x, y);", "return (x > y || y != y) ? x : y;"),
    ("return fmin(x, y);", "return (x < y || y != y) ? x : y;"),
)


def cache_directory() -> Path | None:
    """Where compiled Functions are kept between processes; None when caching is off.

    ``RTAA_CACHE`` names the directory ("" turns caching off); by default it is
    ``$XDG_CACHE_HOME/rtaa`` (``~/.cache/rtaa``).
    """
    configured = os.environ.get("RTAA_CACHE")
    if configured == "":
        return None
    if configured:
        return Path(configured)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rtaa"


def _generate(function: ca.Function, directory: Path) -> Path:
    """`function` as one C file in `directory`, with min and max inline."""
    generator = ca.CodeGenerator(f"{function.name()}.c")
    generator.add(function)
    source = Path(generator.generate(str(directory) + os.sep))
    text = source.read_text()
    for call, inline in _INLINE_MIN_MAX:
        text = text.replace(call, inline)
    source.write_text(text)
    return source


def _compiler() -> str:
    return os.environ.get("CC", "cc")


def _build(source: Path, library: Path, flags: tuple[str, ...]) -> None:
    subprocess.run(
        [_compiler(), *flags, "-fPIC", "-shared", str(source), "-o", str(library), "-lm"],
        check=True, capture_output=True,
    )


def _cached(cache: Path, name: str, source: Path, flags: tuple[str, ...], scratch: Path) -> Path:
    """The cached library of `source`, built first when missing. Its name hashes
    everything the machine code depends on: source, flags, compiler, machine, CasADi."""
    key = [source.read_bytes(), *(f.encode() for f in (
        " ".join(flags), _compiler(), platform.machine(), ca.CasadiMeta.version(),
    ))]
    digest = hashlib.sha256(b"\0".join(key)).hexdigest()[:20]
    library = cache / f"{name}-{digest}.so"
    if not library.exists():
        cache.mkdir(parents=True, exist_ok=True)
        partial = scratch / library.name
        _build(source, partial, flags)
        # Atomic, so that concurrent workers never load a half-written file.
        staged = library.with_name(f"{library.name}.{os.getpid()}.tmp")
        shutil.move(partial, staged)
        os.replace(staged, library)
    return library


def compile_function(
    function: ca.Function, flags: tuple[str, ...] = COMPILER_FLAGS
) -> ca.Function:
    """`function` as generated C built by the system compiler (``$CC``, else ``cc``),
    loaded from the cache directory when it was built before.

    Raises subprocess.CalledProcessError when the compiler fails.
    """
    name = function.name()
    with tempfile.TemporaryDirectory(prefix="rtaa_codegen_") as scratch:
        directory = Path(scratch)
        source = _generate(function, directory)
        cache = cache_directory()
        if cache is not None:
            library: Path | None = None
            try:
                library = _cached(cache, name, source, flags, directory)
                return ca.external(name, str(library))
            except OSError:
                pass  # an unwritable cache: build in the scratch directory instead
            except RuntimeError:
                # A cached file that does not load (truncated, foreign): replace it.
                if library is not None:
                    library.unlink(missing_ok=True)
                    return ca.external(name, str(_cached(cache, name, source, flags, directory)))
        partial = directory / f"{name}.so"
        _build(source, partial, flags)
        # Loaded now; the file may go with the scratch directory.
        return ca.external(name, str(partial))
