"""The world executes what was planned: a `CommandPlan` run by `MissionEnv` (real
highway-env) is, frame by frame, the shared model's prediction of the same plan.

Tolerance: 1e-9 on x, y (m), heading (rad) and speed (m/s) at every frame, the
tolerance of `tests/test_model_vs_highway_env.py` (the model repeats highway-env's
operations up to rounding; measured there ≤ 3e-14).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from shared import SPECS

from rtaa.model.command import Command, CommandPlan
from rtaa.model.state import MonitorInput
from rtaa.monitor.kernel import AdmissibilityKernel
from rtaa.sim import MissionEnv
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import Traffic

pytestmark = pytest.mark.sim

TOLERANCE = 1e-9
MISSION = dataclasses.replace(
    load_mission(SPECS / "adjacent_early.mission"), traffic=Traffic(vehicles=0)
)


def _recorded(env: MissionEnv, plans: list[CommandPlan | Command]) -> np.ndarray:
    """The ego's (x, y, heading, speed) after every frame while `plans` run, one per period."""
    frames: list[list[float]] = []
    road = env.road
    step = road.step

    def recording(dt: float) -> None:
        step(dt)
        ego = env.vehicle
        frames.append([*ego.position, ego.heading, ego.speed])

    road.step = recording  # type: ignore[method-assign]
    for plan in plans:
        env.step(plan)
    return np.array(frames)


def _predicted(inp: MonitorInput, plans: list[CommandPlan | Command]) -> np.ndarray:
    """The kernel's frames for the same per-frame commands (its per-period lane clamp)."""
    kernel = AdmissibilityKernel(MISSION, len(plans), 1, jit=False)
    f = kernel.frames_per_step
    rows = np.vstack([
        (p if isinstance(p, CommandPlan) else CommandPlan.held(p)).per_frame(f) for p in plans
    ])
    kernel.load_plan(inp, rows)
    kernel.evaluate()
    return kernel.frames[:, :4].copy()


# A lane change and a speed profile inside periods (0.2 s steps: 3 frames each), a
# plan that asks for two lanes in one period (executed one lane, as a held command
# is), a plan shorter than the period (its last command held), and a held command.
PLANS: list[CommandPlan | Command] = [
    CommandPlan((Command(1, 25.0), Command(1, 28.0), Command(0, 30.0), Command(0, 24.0),
                 Command(0, 20.0)), 3),
    CommandPlan((Command(0, 18.0), Command(1, 18.0), Command(2, 26.0), Command(2, 30.0),
                 Command(3, 30.0)), 3),
    CommandPlan((Command(1, 22.0), Command(1, 12.0)), 5),
    Command(2, 27.0),
]


def test_a_plan_executed_by_the_world_is_the_models_frame_by_frame_prediction():
    env = MissionEnv(MISSION, seed=0)
    inp = env.world_state()
    observed = _recorded(env, PLANS)
    predicted = _predicted(inp, PLANS)  # type: ignore[arg-type]
    assert observed.shape == predicted.shape == (len(PLANS) * 15, 4)
    # The plans move the ego: lanes 0 → 1 (one lane per period) → 2, speeds 12..30 m/s.
    lanes = np.rint(observed[:, 1] / MISSION.road.lane_width)
    assert {0, 1, 2} <= set(lanes.tolist()) and np.ptp(observed[:, 3]) > 8.0
    np.testing.assert_allclose(observed, predicted, rtol=0, atol=TOLERANCE)


def test_a_plan_asking_two_lanes_in_one_period_moves_one_lane_like_a_held_command():
    env = MissionEnv(MISSION, seed=0)
    env.step(PLANS[0])  # now driving toward lane 0
    start = env.world_state().lane
    env.step(PLANS[1])  # asks for lanes 1, 2 and 3 within one period
    assert env.vehicle.target_lane_index[2] == start + 1


def test_a_plan_with_a_non_finite_command_is_refused_before_anything_moves():
    env = MissionEnv(MISSION, seed=0)
    before = env.world_state()
    broken = CommandPlan((Command(1, 25.0), Command(1, float("nan"))), 3)
    with pytest.raises(ValueError, match="finite"):
        env.step(broken)
    assert env.world_state().x == before.x
