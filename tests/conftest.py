"""Shared test set-up: hypothesis profiles and fixtures for the worlds many modules
build (`shared` has the same worlds as plain functions, and the repository's paths).

Hypothesis profiles, chosen by ``RTAA_HYPOTHESIS_PROFILE`` (default ``dev``):

- ``dev``: few examples per property, for the inner loop (``pytest``);
- ``ci``: more examples, what ``make test`` and ``.ci/run`` use;
- ``explore``: new random examples on every run, many of them, to look for bugs.

``dev`` and ``ci`` are derandomized: each run tries the same examples, so a property
test's required branches (`branches.requires`) either ran or did not, never by luck,
and a failure is reproducible; ``explore`` finds new ones.

A test keeps its own ``max_examples`` only when one example is far more expensive
than usual (a whole episode, a highway-env run): it then runs that many under
every profile.
"""

from __future__ import annotations

import os

import pytest
from highway_env.road.road import Road
from hypothesis import HealthCheck, settings
from shared import ordered_world, small_world

from rtaa.spec.mission import Mission

PROFILE_VARIABLE = "RTAA_HYPOTHESIS_PROFILE"
"""The environment variable naming the hypothesis profile."""

settings.register_profile(
    "dev", max_examples=30, derandomize=True, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "ci", max_examples=100, derandomize=True, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "explore", max_examples=200, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get(PROFILE_VARIABLE, "dev"))


@pytest.fixture
def small() -> Mission:
    """`shared.small_world()`: no traffic, one checkpoint, one restricted band."""
    return small_world()


@pytest.fixture
def ordered() -> Mission:
    """`shared.ordered_world()`: traffic, two checkpoints in order, a restricted band."""
    return ordered_world()


@pytest.fixture(autouse=True)
def _sim_marker_is_honest(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch):
    """A test that steps a highway-env road (`Road.act`) must be marked `sim`, so that
    ``pytest -m "not sim"`` really leaves out every test that runs highway-env."""
    stepped: list[bool] = []
    act = Road.act

    def counted(self: Road, *args: object, **kwargs: object) -> None:
        stepped.append(True)
        act(self, *args, **kwargs)

    monkeypatch.setattr(Road, "act", counted)
    yield
    if stepped and request.node.get_closest_marker("sim") is None:
        pytest.fail("this test steps highway-env: mark it `sim`", pytrace=False)
