"""Generated C (`rtaa.model.codegen`): cached on disk, nothing left in the working directory."""

from __future__ import annotations

import os

import casadi as ca
import numpy as np
import pytest

from rtaa.errors import CompilerFailed, CompilerUnavailable
from rtaa.model import codegen
from rtaa.model.codegen import _generate, cache_directory, compile_function

pytestmark = pytest.mark.compile


def _function(name: str) -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function(name, [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.fmax(x[0], x[1]))])


def _same(built: ca.Function, reference: ca.Function) -> None:
    for point in ([0.3, -2.0], [1e3, 7.5], [-0.0, np.nan]):
        np.testing.assert_array_equal(np.array(built(point)), np.array(reference(point)))


def test_without_a_cache_the_library_is_built_aside_and_nothing_lands_in_the_cwd(
    tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("RTAA_CACHE", "")
    assert cache_directory() is None
    reference = _function("codegen_uncached")
    _same(compile_function(reference), reference)
    assert list(tmp_path.iterdir()) == []


def test_a_cached_library_is_reused_by_the_next_build(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("RTAA_CACHE", str(cache))
    reference = _function("codegen_cached")
    _same(compile_function(reference), reference)
    (library,) = cache.glob("codegen_cached-*.so")
    stamp = library.stat().st_mtime_ns
    _same(compile_function(reference), reference)
    assert library.stat().st_mtime_ns == stamp  # loaded, not rebuilt
    assert sorted(p.name for p in cache.iterdir()) == [library.name, library.name + ".sha256"]


def test_an_unwritable_cache_falls_back_to_a_private_build(tmp_path, monkeypatch):
    blocked = tmp_path / "file"
    blocked.write_text("not a directory")
    monkeypatch.setenv("RTAA_CACHE", str(blocked / "cache"))
    reference = _function("codegen_blocked")
    _same(compile_function(reference), reference)


def test_a_cached_library_that_does_not_load_is_rebuilt(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("RTAA_CACHE", str(cache))
    reference = _function("codegen_corrupt")
    compile_function(reference)
    (library,) = cache.glob("codegen_corrupt-*.so")
    library.write_bytes(b"not a shared library")
    _same(compile_function(reference), reference)
    assert library.read_bytes()[:4] == b"\x7fELF"


def test_another_compiler_gets_its_own_cached_library(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("RTAA_CACHE", str(cache))
    reference = _function("codegen_compilers")
    compile_function(reference)
    monkeypatch.setenv("CC", "gcc")
    compile_function(reference)
    assert len(list(cache.glob("codegen_compilers-*.so"))) == 2


@pytest.mark.parametrize("cached", [False, True], ids=["no cache", "cache"])
def test_a_missing_compiler_is_reported(monkeypatch, tmp_path, cached):
    monkeypatch.setenv("RTAA_CACHE", str(tmp_path / "cache") if cached else "")
    monkeypatch.setenv("CC", os.fspath(tmp_path / "no-such-compiler"))
    with pytest.raises(CompilerUnavailable, match="no C compiler"):
        compile_function(_function("codegen_no_compiler"))


@pytest.mark.parametrize("cached", [False, True], ids=["no cache", "cache"])
def test_a_failing_compiler_is_reported(monkeypatch, tmp_path, cached):
    monkeypatch.setenv("RTAA_CACHE", str(tmp_path / "cache") if cached else "")
    monkeypatch.setenv("CC", "false")  # exits 1 whatever it is given
    with pytest.raises(CompilerFailed, match=r"the C compiler failed \(exit 1\)"):
        compile_function(_function("codegen_failing_compiler"))


def test_generated_min_and_max_are_inline_not_libm_calls(tmp_path):
    x = ca.SX.sym("x", 2)
    source = _generate(ca.Function("codegen_min_max", [x], [ca.fmin(x[0], x[1])]), tmp_path)
    text = source.read_text()
    assert "return fmin(x, y);" not in text
    assert "return (x < y || y != y) ? x : y;" in text



def test_generated_entry_prefetches_its_code_and_computes_the_same(tmp_path, monkeypatch):
    monkeypatch.setenv("RTAA_CACHE", str(tmp_path / "cache"))
    reference = _function("codegen_prefetch")
    text = _generate(reference, tmp_path).read_text()
    entry = text.index("CASADI_SYMBOL_EXPORT int codegen_prefetch(const casadi_real** arg")
    assert "rtaa_prefetch_code((const void *) &codegen_prefetch);" in text[entry:]
    assert text.startswith("#ifndef _GNU_SOURCE")
    _same(compile_function(reference), reference)

def _cached_library(cache, name: str):
    (library,) = cache.glob(f"{name}-*.so")
    return library


def test_a_cached_library_whose_bytes_changed_is_not_loaded_but_rebuilt(tmp_path, monkeypatch):
    # Flip bytes in the middle of the file: it may still load, and compute
    # something else (or crash), so the hash must catch it before dlopen.
    cache = tmp_path / "cache"
    monkeypatch.setenv("RTAA_CACHE", str(cache))
    reference = _function("codegen_tampered")
    compile_function(reference)
    library = _cached_library(cache, "codegen_tampered")
    good = library.read_bytes()
    data = bytearray(good)
    for i in range(len(data) // 2, len(data) // 2 + 64):
        data[i] ^= 0xFF
    library.write_bytes(bytes(data))
    _same(compile_function(reference), reference)
    assert library.read_bytes() == good  # rebuilt, and the record matches again


def test_a_cached_library_without_its_hash_record_is_rebuilt(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("RTAA_CACHE", str(cache))
    reference = _function("codegen_unrecorded")
    compile_function(reference)
    library = _cached_library(cache, "codegen_unrecorded")
    library.with_name(library.name + ".sha256").unlink()
    stamp = library.stat().st_mtime_ns
    _same(compile_function(reference), reference)
    assert library.stat().st_mtime_ns != stamp
    assert library.with_name(library.name + ".sha256").exists()


def test_a_read_only_cache_with_a_bad_file_builds_privately_and_says_so_once(
    tmp_path, monkeypatch, capsys
):
    cache = tmp_path / "cache"
    monkeypatch.setenv("RTAA_CACHE", str(cache))
    reference = _function("codegen_readonly")
    compile_function(reference)
    library = _cached_library(cache, "codegen_readonly")
    library.write_bytes(b"\x7fELF garbage")

    def read_only(path, data):  # what writing into a read-only directory does (also as root)
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(codegen, "_store", read_only)
    _same(compile_function(reference), reference)
    _same(compile_function(reference), reference)
    assert library.read_bytes() == b"\x7fELF garbage"  # left alone, never loaded
    err = capsys.readouterr().err
    assert err.count("not using the kernel cache") == 1


def test_an_unwritable_cache_is_reported_once_on_stderr(tmp_path, monkeypatch, capsys):
    blocked = tmp_path / "file"
    blocked.write_text("not a directory")
    monkeypatch.setenv("RTAA_CACHE", str(blocked / "cache"))
    _same(compile_function(_function("codegen_said_a")), _function("codegen_said_a"))
    _same(compile_function(_function("codegen_said_b")), _function("codegen_said_b"))
    err = capsys.readouterr().err
    assert err.count("not using the kernel cache") == 1
    assert str(blocked / "cache") in err


def test_a_missing_compiler_is_a_compiler_unavailable_error(monkeypatch, tmp_path):
    monkeypatch.setenv("RTAA_CACHE", "")
    monkeypatch.setenv("CC", os.fspath(tmp_path / "no-such-compiler"))
    with pytest.raises(CompilerUnavailable, match="no C compiler"):
        compile_function(_function("codegen_unavailable"))
