"""Two things the README shows, checked: every ``mission`` block in it checks clean, and
it names every diagnostic code.

Nothing else of the README is checked here: the outputs it quotes (``rtaa check``,
``rtaa run`` and ``rtaa bench`` lines, tables, timings) are copied from recorded runs
and are not re-run or compared by any test.
"""

from __future__ import annotations

import re

from shared import ROOT

from rtaa.spec.compile import check_text

README = (ROOT / "README.md").read_text()


def test_every_mission_block_of_the_readme_checks_clean():
    fences = re.findall(r"```(\w*)\n(.*?)```", README, re.S)
    blocks = [body for _, body in fences if body.startswith("mission ")]
    assert blocks
    for block in blocks:
        result = check_text(block, "README.md")
        assert result.ok and not result.diagnostics, result.diagnostics


def test_readme_names_every_diagnostic_code():
    from rtaa.spec.diagnostics import CODES

    for code in CODES:
        assert code in README
