"""CasADi Functions as generated C, built with the system compiler and kept on disk.

`compile_function` generates C for a Function, builds a shared library with
``cc`` and loads it (`casadi.external`). Building takes seconds, so the library
is kept in a cache directory under the hash of its source and flags
(`cache_directory`): the next process — a campaign worker, the next test run —
loads it at once. The cache is not trusted blindly: a SHA-256 of each library
is recorded beside it (``NAME.so.sha256``) and checked before the library is
loaded, and what is loaded is a private copy of the checked bytes; a library
that fails the check is rebuilt. Without a usable cache (none configured, or
one that cannot be written, which is said once on stderr) it is built in a
private temporary directory that is removed once the library is loaded;
nothing is written to the working directory.

The generated entry point first prefetches the library's own code: called
after a period of simulation, its code is cold, and fetched a line at a time
it costs more than the computation (`_PREFETCH_HELPER`).

`compile_library` also builds, into the same library, the thin call path of
`rtaa.model.direct` (a CPython extension calling the entry point on bound
buffers), when the interpreter's C headers are there.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import casadi as ca

from rtaa.errors import CompilerFailed, CompilerUnavailable
from rtaa.model.direct import entry_source, load_entry, python_include

__all__ = [
    "COMPILER_FLAGS",
    "Library",
    "cache_directory",
    "compile_function",
    "compile_library",
]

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


# Inside an episode each evaluation follows a period of simulation that has
# evicted the library's code, and executing cold straight-line code stalls on one
# instruction-cache line at a time (≈ 0.5 µs per KB here). The entry point first
# asks for all of the library's code at once (prefetches run in parallel), so the
# code then executes from L2 (bench/monitor_cost.py --episodes; a no-op where the
# ELF program headers are not available).
_PREFETCH_HELPER = r"""
#if defined(__GNUC__) && defined(__linux__)
#include <link.h>
#define RTAA_PREFETCH_CODE 1
static const char *rtaa_code_start, *rtaa_code_end;
static int rtaa_find_code(struct dl_phdr_info *info, size_t size, void *data) {
  const char *self = (const char *) data;
  int i;
  (void) size;
  for (i = 0; i < info->dlpi_phnum; ++i) {
    const ElfW(Phdr) *segment = &info->dlpi_phdr[i];
    const char *start = (const char *) (info->dlpi_addr + segment->p_vaddr);
    if (segment->p_type != PT_LOAD || !(segment->p_flags & PF_X)) continue;
    if (self >= start && self < start + segment->p_memsz) {
      rtaa_code_end = start + segment->p_memsz;
      rtaa_code_start = start;
      return 1;
    }
  }
  return 0;
}
static void rtaa_prefetch_code(const void *self) {
  const char *line;
  if (!rtaa_code_start) dl_iterate_phdr(rtaa_find_code, (void *) self);
  for (line = rtaa_code_start; line < rtaa_code_end; line += 64) __builtin_prefetch(line, 0, 2);
}
#endif
"""


def _with_code_prefetch(text: str, name: str) -> str:
    """`text` whose exported `name` first prefetches the library's executable segment."""
    entry = (f"CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res, "
             "casadi_int* iw, casadi_real* w, int mem){")
    if entry not in text or "#include <math.h>" not in text:
        return text  # not the layout this was written for: leave it as generated
    prefetch = f"\n#ifdef RTAA_PREFETCH_CODE\n  rtaa_prefetch_code((const void *) &{name});\n#endif"
    text = text.replace(entry, entry + prefetch, 1)
    text = text.replace("#include <math.h>", "#include <math.h>\n" + _PREFETCH_HELPER, 1)
    # dl_iterate_phdr is a GNU extension, declared only with _GNU_SOURCE before any include.
    return "#ifndef _GNU_SOURCE\n#define _GNU_SOURCE\n#endif\n" + text


def _generate(function: ca.Function, directory: Path, entry: bool = False) -> Path:
    """`function` as one C file in `directory`, with min and max inline and its
    code prefetched on entry; with `entry`, the thin call path's extension after it."""
    generator = ca.CodeGenerator(f"{function.name()}.c")
    generator.add(function)
    source = Path(generator.generate(str(directory) + os.sep))
    text = source.read_text()
    for call, inline in _INLINE_MIN_MAX:
        text = text.replace(call, inline)
    text = _with_code_prefetch(text, function.name())
    if entry:
        text += entry_source(function.name())
    source.write_text(text)
    return source


def _compiler() -> str:
    return os.environ.get("CC", "cc")


def _build(source: Path, library: Path, flags: tuple[str, ...]) -> None:
    command = [_compiler(), *flags, "-fPIC", "-shared", str(source), "-o", str(library), "-lm"]
    try:
        subprocess.run(command, check=True, capture_output=True)
    except FileNotFoundError as err:
        raise CompilerUnavailable(
            err.errno, f"no C compiler: {_compiler()!r} was not found (set CC, or install cc)",
            _compiler(),
        ) from None
    except subprocess.CalledProcessError as err:
        said = err.stderr.decode(errors="replace").strip().splitlines() if err.stderr else []
        raise CompilerFailed(
            f"the C compiler failed (exit {err.returncode})" + (f": {said[0]}" if said else "")
        ) from None


_warned: set[str] = set()


def _not_cached(cache: Path, why: str) -> None:
    """Say once per process, on stderr, that the cache is not used, and why."""
    if str(cache) not in _warned:
        _warned.add(str(cache))
        print(f"rtaa: not using the kernel cache {cache}: {why}; building privately",
              file=sys.stderr)


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _verified(library: Path) -> bytes | None:
    """The bytes of `library` if its recorded content hash matches them, else None."""
    record = library.with_name(library.name + ".sha256")
    try:
        data, expected = library.read_bytes(), record.read_text().strip()
    except OSError:
        return None
    return data if _digest(data) == expected else None


def _store(library: Path, data: bytes) -> None:
    """Write `data` and its content hash into the cache, each atomically, so
    concurrent workers never see a half-written file."""
    library.parent.mkdir(parents=True, exist_ok=True)
    record = library.with_name(library.name + ".sha256")
    for path, content in ((record, _digest(data).encode()), (library, data)):
        staged = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        staged.write_bytes(content)
        os.replace(staged, path)


def _key(source: Path, flags: tuple[str, ...]) -> str:
    """A hash of everything the machine code depends on: source, flags,
    compiler, machine, CasADi."""
    key = [source.read_bytes(), *(f.encode() for f in (
        " ".join(flags), _compiler(), platform.machine(), ca.CasadiMeta.version(),
    ))]
    return hashlib.sha256(b"\0".join(key)).hexdigest()[:20]


@dataclass(frozen=True)
class Library:
    """A Function built to a shared library and loaded."""

    function: ca.Function
    """The library's Function (`casadi.external`)."""
    entry: ModuleType | None
    """The same library as the thin call path's extension (`rtaa.model.direct`: its
    ``Bound``), or None when it was not built."""


def _load(name: str, library: Path, entry: bool) -> Library:
    """The Function of the built `library`, and its extension when built with one."""
    function = ca.external(name, str(library))
    return Library(function, load_entry(name, library) if entry else None)


def _load_private(name: str, data: bytes, scratch: Path, entry: bool) -> Library:
    """Load `data` from a private copy: the bytes whose hash was checked are the
    bytes loaded, whatever happens to the cache meanwhile."""
    private = scratch / f"{name}.loaded.so"
    private.write_bytes(data)
    return _load(name, private, entry)


def _from_cache(cache: Path, name: str, source: Path, flags: tuple[str, ...],
                scratch: Path, entry: bool) -> Library:
    """The Function from the cache, built into it first when missing or when the
    cached file fails its hash; None (after saying so once) when the cache
    cannot be written (the library is then the one built privately)."""
    library = cache / f"{name}-{_key(source, flags)}.so"
    data = _verified(library)
    if data is not None:
        try:
            return _load_private(name, data, scratch, entry)
        except (RuntimeError, ImportError):
            pass  # verified but does not load here (a foreign machine): rebuild
    partial = scratch / library.name
    _build(source, partial, flags)
    built = partial.read_bytes()
    try:
        _store(library, built)
    except OSError as err:
        _not_cached(cache, err.strerror or str(err))  # built privately all the same
    return _load_private(name, built, scratch, entry)


def compile_function(
    function: ca.Function, flags: tuple[str, ...] = COMPILER_FLAGS
) -> ca.Function:
    """`function` as generated C built by the system compiler (``$CC``, else ``cc``),
    loaded from the cache directory when it was built before.

    A cached library is loaded only when the content hash recorded beside it
    matches; otherwise it is rebuilt. Raises `CompilerUnavailable` when there is
    no compiler, `CompilerFailed` when the compiler fails.
    """
    return compile_library(function, flags, entry=False).function


def compile_library(
    function: ca.Function, flags: tuple[str, ...] = COMPILER_FLAGS, entry: bool = True
) -> Library:
    """As `compile_function`, and with `entry` (on Linux, when the interpreter's C
    headers are there) the same library built as the thin call path's extension too."""
    name = function.name()
    # Linux alone: elsewhere a shared library may not leave the interpreter's symbols
    # undefined without more linker flags.
    include = python_include() if entry and sys.platform.startswith("linux") else None
    if include is not None:
        # The extension is built for this interpreter: its ABI is part of the key.
        flags = (*flags, f"-I{include}", f"-DRTAA_ABI={sysconfig.get_config_var('SOABI')}")
    with tempfile.TemporaryDirectory(prefix="rtaa_codegen_") as scratch:
        directory = Path(scratch)
        source = _generate(function, directory, include is not None)
        cache = cache_directory()
        if cache is not None:
            return _from_cache(cache, name, source, flags, directory, include is not None)
        partial = directory / f"{name}.so"
        _build(source, partial, flags)
        # Loaded now; the file may go with the scratch directory.
        return _load(name, partial, include is not None)
