"""One `WorldState` per decision: the planner, the fault injector, the monitor shield,
the observation and the viewer all read the world's one snapshot of the instant."""

from __future__ import annotations

import dataclasses

import gymnasium
import numpy as np
import pytest
from shared import SPECS

from rtaa.sim.env import MissionEnv, mission_env
from rtaa.sim.runner import Episode, RunSettings
from rtaa.spec.compile import load_mission

pytestmark = [pytest.mark.sim, pytest.mark.compile]

SPEC = SPECS / "adjacent_early.mission"


def _counting(monkeypatch: pytest.MonkeyPatch, world: MissionEnv) -> list[int]:
    """The decision count of `world` at each `world_state` build of `world` itself."""
    builds: list[int] = []
    build = MissionEnv.world_state

    def counted(self: MissionEnv) -> object:
        if self is world:
            builds.append(self._decisions)
        return build(self)

    monkeypatch.setattr(MissionEnv, "world_state", counted)
    return builds


def test_a_guarded_faulted_episode_builds_one_world_state_per_decision(monkeypatch):
    settings = RunSettings(schedule="checkpoint_persistent", monitor="rtaa", seed=0, steps=25)
    episode = Episode(load_mission(SPEC), settings, render=True)
    builds = _counting(monkeypatch, episode.world)
    frames = []
    result = episode.run(on_step=lambda _: frames.append(episode.render()),
                         on_start=lambda: frames.append(episode.render()))
    # the run exercised what the count is about: faults active, commands rejected
    assert result.fault_steps > 0
    assert result.rejections > 0
    # one build per decision instant: the reset's, then one after every step
    assert builds == list(range(result.steps + 1))
    assert len(frames) == result.steps + 1


def _same(a: object, b: object) -> bool:
    """Field by field, arrays element by element."""
    if dataclasses.is_dataclass(a) and dataclasses.is_dataclass(b):
        return all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray):
        return bool(np.array_equal(a, b))
    return a == b


def test_the_snapshot_is_the_world_at_the_instant_and_is_rebuilt_after_a_step():
    world = MissionEnv(load_mission(SPEC), seed=0)
    first = world.decision_state()
    assert world.decision_state() is first
    assert _same(first, world.world_state())
    world.step(world.action_space.sample())
    second = world.decision_state()
    assert second is not first
    assert second.time > first.time
    assert _same(second, world.world_state())
    world.reset(seed=1)
    assert _same(world.decision_state(), world.world_state())


def test_wrappers_find_the_mission_env_typed_and_refuse_any_other():
    world = MissionEnv(load_mission(SPEC))
    assert mission_env(gymnasium.wrappers.RecordEpisodeStatistics(world)) is world
    with pytest.raises(TypeError, match="MissionEnv"):
        mission_env(gymnasium.make("CartPole-v1"))
