"""A spec `rtaa check` accepts must run: every mission the generators of
`rtaa.testing` produce either is rejected by the checks or runs a few decisions
under no monitor and under the successor-safe monitor, without an exception.

Also: the default step limit of a run comes from the mission's time budget.
"""

from __future__ import annotations

import dataclasses

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shared import SPEC_FILES

from rtaa.sim.runner import Episode, RunSettings
from rtaa.sim.world import default_decisions
from rtaa.spec.compile import check_text, load_mission
from rtaa.spec.feasibility import analyse
from rtaa.spec.format import format_spec
from rtaa.spec.mission import Budget, Mission
from rtaa.testing import missions
from rtaa.testing.ast import spec_files

pytestmark = pytest.mark.compile

DRAWS = 8


def _rejected(mission: Mission) -> bool:
    """What `rtaa check` would say about a compiled mission: any error."""
    return any(f.code.startswith("E-") for f in analyse(mission))


def _runs(mission: Mission, monitors: tuple[str, ...] = ("none", "rtaa")) -> None:
    for monitor in monitors:
        result = Episode(mission, RunSettings(steps=3, monitor=monitor)).run()
        assert 1 <= len(result.records) <= 3


@pytest.mark.sim
@settings(max_examples=1, database=None, suppress_health_check=[HealthCheck.data_too_large])
@given(data=st.data())
def test_every_generated_mission_is_rejected_or_runs(data: st.DataObject) -> None:
    ran = rejected = 0
    for _ in range(DRAWS):
        mission = data.draw(missions())
        if _rejected(mission):
            rejected += 1
            continue
        _runs(mission)
        ran += 1
    assert ran + rejected == DRAWS
    assert ran >= 1  # the interesting branch was exercised


@pytest.mark.sim
@settings(max_examples=1, database=None, suppress_health_check=[HealthCheck.data_too_large])
@given(data=st.data())
def test_every_generated_file_check_accepts_runs(data: st.DataObject) -> None:
    # Generated syntax trees are mostly rejected; the shipped specs (accepted)
    # go through the same path so that the run branch is always taken.
    texts = [format_spec(data.draw(spec_files())) for _ in range(5)]
    texts += [p.read_text() for p in SPEC_FILES[:1]]
    ran = 0
    for text in texts:
        result = check_text(text)
        if not result.ok or result.mission is None:
            continue
        _runs(result.mission, ("none",))  # the monitor's kernels: the test above
        ran += 1
    assert ran >= 1


def test_the_default_step_limit_comes_from_the_time_budget() -> None:
    mission = load_mission(SPEC_FILES[0])
    long = dataclasses.replace(mission, budget=Budget(time=80.0, fuel=None))
    assert default_decisions(long) >= 80 / long.monitor.step
    assert Episode(long, RunSettings()).limit == default_decisions(long)
    assert Episode(long, RunSettings(steps=5)).limit == 5
    for path in SPEC_FILES:
        spec = load_mission(path)
        if spec.budget.time is not None:
            assert default_decisions(spec) >= spec.budget.time / spec.monitor.step
