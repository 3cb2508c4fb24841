"""What the README shows is true: its mission example checks clean, its outputs are real."""

from __future__ import annotations

import re
from pathlib import Path

from rtaa.spec.compile import check_text

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def test_readme_mission_example_checks_clean():
    fences = re.findall(r"```(\w*)\n(.*?)```", README, re.S)
    blocks = [body for _, body in fences if body.startswith("mission ")]
    assert blocks
    for block in blocks:
        result = check_text(block, "README.md")
        assert result.ok and not result.diagnostics, result.diagnostics


def test_readme_shows_every_diagnostic_code():
    from rtaa.spec.diagnostics import CODES

    for code in CODES:
        assert code in README
