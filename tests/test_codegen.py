"""Generated C (`rtaa.model.codegen`): cached on disk, nothing left in the working directory."""

from __future__ import annotations

import os
import subprocess

import casadi as ca
import numpy as np
import pytest

from rtaa.model.codegen import _generate, cache_directory, compile_function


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
    assert sorted(p.name for p in cache.iterdir()) == [library.name]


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
    with pytest.raises(FileNotFoundError):
        compile_function(_function("codegen_no_compiler"))


@pytest.mark.parametrize("cached", [False, True], ids=["no cache", "cache"])
def test_a_failing_compiler_is_reported(monkeypatch, tmp_path, cached):
    monkeypatch.setenv("RTAA_CACHE", str(tmp_path / "cache") if cached else "")
    monkeypatch.setenv("CC", "false")  # exits 1 whatever it is given
    with pytest.raises(subprocess.CalledProcessError):
        compile_function(_function("codegen_failing_compiler"))


def test_generated_min_and_max_are_inline_not_libm_calls(tmp_path):
    x = ca.SX.sym("x", 2)
    source = _generate(ca.Function("codegen_min_max", [x], [ca.fmin(x[0], x[1])]), tmp_path)
    text = source.read_text()
    assert "return fmin(x, y);" not in text
    assert "return (x < y || y != y) ? x : y;" in text
