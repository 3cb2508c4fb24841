"""The tree keeps its rooms (DESIGN.md), and ruff and mypy pass as configured."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
from shared import ROOT

STDLIB = set(sys.stdlib_module_names) | {"__future__"}

# package → the top-level modules and rtaa packages it may import (DESIGN.md); every
# room may import the one error module, `rtaa.errors` (ERRORS below).
ERRORS = "rtaa.errors"
ROOMS: dict[str, set[str]] = {
    "spec": {"lark", "rtaa.spec", ERRORS},
    "model": {"numpy", "casadi", "rtaa.model", ERRORS},
    "monitor": {
        "numpy",
        "casadi",
        "rtaa.spec",
        "rtaa.model",
        "rtaa.monitor",
        "rtaa.registry",
        ERRORS,
    },
    "fallback": {"numpy", "casadi", "rtaa.spec", "rtaa.model", "rtaa.fallback", "rtaa.registry",
                 ERRORS},
    # The assurance loop, one module: it composes monitor and fallback.
    "assurance.py": {"rtaa.spec", "rtaa.model", "rtaa.monitor", "rtaa.fallback", ERRORS},
    "testing": {"hypothesis", "numpy", "rtaa.spec", "rtaa.model", "rtaa.monitor", "rtaa.testing",
                ERRORS},
    # The language server: the spec's checks, served with pygls; the fallback registry's
    # names only, as `rtaa check` reads them.
    "lsp": {"pygls", "lsprotocol", "rtaa.spec", "rtaa.fallback", "rtaa.lsp", ERRORS},
}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _allowed(module: str, room: set[str]) -> bool:
    top = module.split(".")[0]
    if top in STDLIB:
        return True
    if top != "rtaa":
        return top in room
    return any(module == r or module.startswith(r + ".") for r in room if r.startswith("rtaa"))


@pytest.mark.parametrize("package", sorted(ROOMS))
def test_package_imports_only_what_its_room_allows(package):
    where = ROOT / "rtaa" / package
    paths = [where] if where.suffix == ".py" else list(where.rglob("*.py"))
    assert paths, f"no module in the room {package}"
    offenders = {
        f"{path.relative_to(ROOT)}: {module}"
        for path in paths
        for module in _imports(path)
        if not _allowed(module, ROOMS[package])
    }
    assert not offenders


def test_ruff_is_clean():
    proc = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--output-format", "concise", "."],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_mypy_is_clean():
    proc = subprocess.run(
        [sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
