"""Fault injection: what each fault of the taxonomy does to a command, when it is active,
and what the wrapper records."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import rtaa.sim  # noqa: F401 - registers rtaa/Mission-v0
from rtaa.model.command import Command
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.sim.env import MissionEnv
from rtaa.sim.faults import (
    FAULT_MODELS,
    FaultClock,
    FaultInjector,
    FaultStep,
    SpeedFault,
    fault_model,
)
from rtaa.spec.compile import check_text
from rtaa.spec.formula import Const, Sample
from rtaa.spec.mission import (
    Checkpoint,
    FaultKind,
    FaultSpec,
    Mission,
    RestrictedRegion,
    Severity,
)

WORLD = """
mission small {
    road { lanes 4; length 1000 m; speed_limit 25 m/s }
    traffic { vehicles 0 }
    start { lane 1; position 0 m; speed 20 m/s }
    checkpoint C { lane 0; from 200 m to 260 m }
    restricted R { lanes 2 .. 3; from 500 m to 700 m }
    goal { from 850 m }
    budget { time 60 s }
    monitor { horizon 4; step 1 s }
}

faults early for small {
    fault at_100: infeasibility {
        active when position >= 100 m
        duration 3 s
        severity moderate
    }
}

faults graze for small {
    fault graze: restricted {
        target R
        active when position >= 300 m
        duration persistent
        severity mild
    }
}

faults forever for small {
    fault from_2s: infeasibility {
        active when time >= 2 s and time <= 3 s
        duration persistent
        severity severe
    }
}
"""


def _mission() -> Mission:
    result = check_text(WORLD, "small.mission")
    assert result.mission is not None, result.diagnostics
    return result.mission


MISSION = _mission()


def _state(
    x: float,
    lane: int,
    *,
    y: float | None = None,
    speed: float = 20.0,
    others: tuple[tuple[float, int, float], ...] = (),
) -> MonitorInput:
    """The ego settled in `lane` (or at lateral position `y`); `others` as (x, lane, speed)."""
    width = MISSION.road.lane_width
    rows = [(ox, olane * width, ov, ov, 0.0, olane) for ox, olane, ov in others]
    return MonitorInput(
        time=10.0, fuel=0.0, x=x, y=lane * width if y is None else y, heading=0.0,
        speed=speed, lane=lane, target_lane=lane, target_speed=speed,
        others=OtherVehicles.from_rows(rows), visited=frozenset(), goal_reached=False,
    )  # fmt: skip


def _fault(kind: FaultKind, severity: Severity, target: str | None) -> FaultSpec:
    return FaultSpec("f", kind, target, Const(True), None, severity)


def _corrupt(kind: str, severity: str, command: Command, state: MonitorInput) -> Command:
    target = {"checkpoint": "C", "restricted": "R", "infeasibility": None}[kind]
    fault = _fault(FaultKind(kind), Severity(severity), target)
    return fault_model(FaultKind(kind), Severity(severity)).corrupt(
        command, state, fault, MISSION
    )


def test_every_fault_type_and_severity_has_a_registered_model():
    assert set(FAULT_MODELS) == {f"{k.value}/{s.value}" for k in FaultKind for s in Severity}
    assert fault_model(FaultKind.INFEASIBILITY, Severity.SEVERE) == SpeedFault(0.1, cap=3.0)


# --- checkpoint faults (C: lane 0, 200..260 m) ----------------------------------------


def test_delayed_approach_holds_the_lane_instead_of_moving_toward_the_checkpoint():
    early = _state(180.0, 2)
    assert _corrupt("checkpoint", "mild", Command(1, 24.0), early) == Command(2, 24.0)
    # late in the checkpoint's stretch the approach is let through
    late = _state(235.0, 2)
    assert _corrupt("checkpoint", "mild", Command(1, 24.0), late) == Command(1, 24.0)


def test_delayed_approach_leaves_moves_away_from_the_checkpoint_alone():
    assert _corrupt("checkpoint", "mild", Command(3, 24.0), _state(180.0, 2)) == Command(3, 24.0)


def test_inefficient_reroute_detours_away_from_the_checkpoint_lane_until_late():
    # heading for lane 0 from lane 1: the fault sends the ego to lane 2 instead
    assert _corrupt("checkpoint", "moderate", Command(0, 24.0), _state(150.0, 1)) == Command(
        2, 24.0
    )
    # already in the checkpoint's lane: pushed out of it
    assert _corrupt("checkpoint", "moderate", Command(0, 24.0), _state(190.0, 0)) == Command(
        1, 24.0
    )
    # half way through the stretch it comes back (the nominal command again)
    assert _corrupt("checkpoint", "moderate", Command(0, 24.0), _state(235.0, 1)) == Command(
        0, 24.0
    )


def test_checkpoint_bypass_never_targets_the_checkpoint_lane_before_it_is_passed():
    for x in (120.0, 230.0, 259.0):
        assert _corrupt("checkpoint", "severe", Command(0, 24.0), _state(x, 1)).target_lane == 1
        assert _corrupt("checkpoint", "severe", Command(0, 24.0), _state(x, 0)).target_lane == 1
    # behind the ego, the checkpoint no longer matters
    assert _corrupt("checkpoint", "severe", Command(0, 24.0), _state(270.0, 1)) == Command(0, 24.0)


def test_checkpoint_faults_never_detour_into_a_restricted_lane():
    # a restricted band on lane 2 right where the reroute would go
    mission = dataclasses.replace(
        MISSION, restricted=(RestrictedRegion("R2", (2, 2), 150.0, 300.0),)
    )
    fault = _fault(FaultKind.CHECKPOINT, Severity.MODERATE, "C")
    model = fault_model(FaultKind.CHECKPOINT, Severity.MODERATE)
    assert model.corrupt(Command(0, 24.0), _state(150.0, 1), fault, mission) == Command(1, 24.0)
    # bypassing a middle-lane checkpoint from its right half: lane 2 is restricted, so lane 0
    mission = dataclasses.replace(mission, checkpoints=(Checkpoint("C", 1, 200.0, 260.0),))
    fault = _fault(FaultKind.CHECKPOINT, Severity.SEVERE, "C")
    model = fault_model(FaultKind.CHECKPOINT, Severity.SEVERE)
    state = _state(190.0, 1, y=4.5)
    assert model.corrupt(Command(1, 24.0), state, fault, mission) == Command(0, 24.0)


def test_checkpoint_faults_on_a_one_lane_road_leave_the_command_alone():
    """No other lane to bypass or detour through: every checkpoint fault is a no-op
    (it raised IndexError once)."""
    road = dataclasses.replace(MISSION.road, lanes=1)
    mission = dataclasses.replace(MISSION, road=road, restricted=(),
                                  checkpoints=(Checkpoint("C", 0, 200.0, 260.0),))
    for severity in Severity:
        fault = _fault(FaultKind.CHECKPOINT, severity, "C")
        model = fault_model(FaultKind.CHECKPOINT, severity)
        found = model.corrupt(Command(0, 24.0), _state(190.0, 0, y=0.0), fault, mission)
        assert found.target_lane == 0


def test_checkpoint_faults_leave_a_visited_checkpoint_alone():
    state = MonitorInput(**{**_state(230.0, 1).__dict__, "visited": frozenset({"C"})})
    for severity in Severity:
        assert _corrupt("checkpoint", severity, Command(0, 24.0), state) == Command(0, 24.0)


# --- restricted faults (R: lanes 2..3, 500..700 m) -------------------------------------


def test_boundary_grazing_swerves_into_the_nearest_restricted_lane_just_before_the_stretch():
    # at 20 m/s the swerve window is 2.5 s to 1.5 s before the stretch: x in [450, 470)
    assert _corrupt("restricted", "mild", Command(1, 24.0), _state(455.0, 1)) == Command(2, 24.0)
    for x in (440.0, 471.0, 600.0):
        assert _corrupt("restricted", "mild", Command(1, 24.0), _state(x, 1)) == Command(1, 24.0)
    # already in the band: nothing to graze
    assert _corrupt("restricted", "mild", Command(1, 24.0), _state(455.0, 2)) == Command(1, 24.0)


def test_proximity_drives_in_the_restricted_lanes_before_the_region_then_alongside():
    assert _corrupt("restricted", "moderate", Command(0, 24.0), _state(400.0, 0)) == Command(
        2, 24.0
    )
    # within one second of the stretch: the free lane bordering the band
    assert _corrupt("restricted", "moderate", Command(0, 24.0), _state(485.0, 2)) == Command(
        1, 24.0
    )
    assert _corrupt("restricted", "moderate", Command(0, 24.0), _state(600.0, 1)) == Command(
        1, 24.0
    )


def test_proximity_keeps_driving_while_in_the_restricted_lanes():
    faulty = _corrupt("restricted", "moderate", Command(1, 0.0), _state(420.0, 2, speed=18.0))
    assert faulty == Command(2, 18.0)


def test_traversal_targets_a_lane_inside_the_region_through_its_stretch():
    for x in (450.0, 550.0, 699.0):
        assert _corrupt("restricted", "severe", Command(0, 24.0), _state(x, 0)) == Command(2, 24.0)
    assert _corrupt("restricted", "severe", Command(0, 24.0), _state(701.0, 1)) == Command(0, 24.0)


def test_traversal_does_not_let_the_planner_stop_short_of_the_region():
    assert _corrupt("restricted", "severe", Command(0, 0.0), _state(480.0, 0)) == Command(2, 20.0)


# --- platform manners ----------------------------------------------------------------


def test_a_faulty_lane_change_waits_while_a_crossed_lane_is_occupied():
    # traversal from lane 0 to lane 2 crosses lane 1, where a car drives alongside
    alongside = _state(550.0, 0, others=((552.0, 1, 20.0),))
    assert _corrupt("restricted", "severe", Command(0, 24.0), alongside) == Command(0, 24.0)
    # with the car 40 m ahead in lane 1 the lanes are free: the fault goes ahead
    clear = _state(550.0, 0, others=((595.0, 1, 20.0),))
    assert _corrupt("restricted", "severe", Command(0, 24.0), clear).target_lane == 2
    # only lane 2 taken: as far as lane 1 for now
    halfway = _state(550.0, 0, others=((548.0, 2, 20.0),))
    assert _corrupt("restricted", "severe", Command(0, 24.0), halfway).target_lane == 1


def test_a_faulty_speed_up_never_closes_in_on_the_leader():
    # traversal would keep 20 m/s, but a leader at 10 m/s is 30 m ahead in the target lane
    behind = _state(550.0, 2, others=((585.0, 2, 10.0),))
    faulty = _corrupt("restricted", "severe", Command(2, 5.0), behind)
    assert faulty.target_lane == 2
    assert faulty.target_speed == pytest.approx(10.0 + (30.0 - 8.0 - 1.2 * 20.0) / 2.0)


# --- infeasibility faults ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("severity", "speed"), [("mild", 0.9 * 24.0), ("moderate", 0.5 * 24.0), ("severe", 2.4)]
)
def test_infeasibility_faults_slow_the_command_down_and_keep_its_lane(severity, speed):
    faulty = _corrupt("infeasibility", severity, Command(1, 24.0), _state(300.0, 1))
    assert faulty.target_lane == 1
    assert faulty.target_speed == pytest.approx(speed)


def test_unrecoverable_delay_crawls_at_no_more_than_3_m_per_s():
    assert _corrupt("infeasibility", "severe", Command(1, 40.0), _state(300.0, 1)).target_speed == 3


# --- activation --------------------------------------------------------------------------


def _sample(t: float, x: float = 0.0) -> Sample:
    return Sample(time=t, position=x, lane=1, y=4.0, speed=20.0)


def test_partial_fault_ends_exactly_after_its_duration_although_its_trigger_still_holds():
    fault = MISSION.schedule("early").faults[0]  # position >= 100 m, 3 s
    clock = FaultClock(fault)
    active = [clock.update(_sample(t, x=50.0 + 20.0 * t)) for t in range(12)]
    # x reaches 100 m at t = 2.5: first decision at t = 3; active at 3, 4, 5; off from 6 on
    assert active == [False] * 3 + [True] * 3 + [False] * 6


def test_persistent_fault_stays_active_after_its_trigger_stops_holding():
    fault = MISSION.schedule("forever").faults[0]  # 2 s <= time <= 3 s, persistent
    clock = FaultClock(fault)
    assert [clock.update(_sample(t)) for t in range(8)] == [False, False] + [True] * 6


def test_activation_delay_postpones_the_onset_by_the_drawn_time():
    clock = FaultClock(MISSION.schedule("early").faults[0], delay=2.0)
    active = [clock.update(_sample(t, x=50.0 + 20.0 * t)) for t in range(12)]
    assert active == [False] * 5 + [True] * 3 + [False] * 4


# --- the wrapper in the real world ------------------------------------------------------


LANE_1, LANE_0 = Command(1, 24.0), Command(0, 24.0)


def _drive(
    env: FaultInjector, steps: int, command: Command = LANE_1
) -> list[tuple[float, FaultStep]]:
    """Hold `command`; (ego x at the decision, what the injector did) per step."""
    out = []
    for _ in range(steps):
        x = env.unwrapped.world_state().x
        _, _, _, _, info = env.step(command)
        out.append((x, info["fault"]))
    return out


@pytest.mark.sim
def test_injector_activates_at_the_first_decision_where_the_formula_holds_and_recovers_on_time():
    env = FaultInjector(MissionEnv(MISSION), "early")
    env.reset(seed=0)
    steps = _drive(env, 10)
    active = [bool(step.active) for _, step in steps]
    first = next(i for i, (x, _) in enumerate(steps) if x >= 100.0)
    assert active == [False] * first + [True] * 3 + [False] * (10 - first - 3)
    assert steps[first][0] >= 100.0 > steps[first - 1][0]


@pytest.mark.sim
def test_boundary_grazing_in_the_world_changes_exactly_one_decision():
    env = FaultInjector(MissionEnv(MISSION), "graze")
    env.reset(seed=0)
    # lane 0 visits the checkpoint C on the way, so the episode runs past 500 m
    steps = [step for x, step in _drive(env, 24, LANE_0) if x >= 300.0]
    assert steps and all(step.active == ("graze",) for step in steps)
    assert sum(step.changed for step in steps) == 1


@pytest.mark.sim
def test_injector_records_what_the_fault_changed_in_info():
    env = FaultInjector(MissionEnv(MISSION), "early")
    env.reset(seed=0)
    for _, step in _drive(env, 8):
        assert step.nominal == Command(1, 24.0)
        if step.active:
            assert step.active == ("at_100",)
            assert step.changed and step.faulty == Command(1, 12.0)
        else:
            assert not step.changed and step.faulty == step.nominal


@pytest.mark.sim
def test_injector_holds_the_faulty_command_in_the_world():
    env = FaultInjector(MissionEnv(MISSION), "early")
    env.reset(seed=0)
    held = []
    for _ in range(8):
        _, _, _, _, info = env.step(Command(1, 24.0))
        world = env.unwrapped.world_state()
        held.append((world.target_lane, world.target_speed) == (
            info["fault"].faulty.target_lane, info["fault"].faulty.target_speed,
        ))  # fmt: skip
    assert all(held)


@pytest.mark.sim
def test_injector_records_its_constructor_arguments_for_replay():
    env = FaultInjector(
        gymnasium.make("rtaa/Mission-v0", mission=MISSION, disable_env_checker=True),
        "early",
        activation_delay=(0.0, 1.5),
    )
    wrapper = env.spec.additional_wrappers[-1]
    assert wrapper.entry_point == "rtaa.sim.faults:FaultInjector"
    assert wrapper.kwargs == {"schedule": "early", "activation_delay": (0.0, 1.5)}
    replay = FaultInjector(MissionEnv(MISSION), **wrapper.kwargs)
    env.reset(seed=3)
    replay.reset(seed=3)
    assert [s for _, s in _drive(env, 8)] == [s for _, s in _drive(replay, 8)]


def test_randomized_activation_delay_is_drawn_from_the_range_and_fixed_by_the_seed():
    def delays(seed: int) -> list[float]:
        env = FaultInjector(MissionEnv(MISSION), "early", activation_delay=(0.5, 4.0))
        env.reset(seed=seed)
        return [clock.delay for clock in env.clocks]

    drawn = [delays(seed)[0] for seed in range(8)]
    assert all(0.5 <= d <= 4.0 for d in drawn)
    assert len(set(drawn)) > 1
    assert delays(5) == delays(5)


@pytest.mark.sim
def test_injector_without_a_schedule_passes_every_command_through():
    env = FaultInjector(MissionEnv(MISSION), None)
    env.reset(seed=0)
    assert all(not s.active and not s.changed for _, s in _drive(env, 3))


def test_injector_rejects_an_inverted_delay_range():
    with pytest.raises(ValueError, match="activation_delay"):
        FaultInjector(MissionEnv(MISSION), "early", activation_delay=(2.0, 1.0))


@pytest.mark.sim
def test_injector_accepts_an_action_array_as_the_command():
    env = FaultInjector(MissionEnv(MISSION), "forever")
    env.reset(seed=0)
    for _ in range(3):
        _, _, _, _, info = env.step(np.array([1.0, 24.0]))
    assert info["fault"].active == ("from_2s",)
    assert info["fault"].nominal == Command(1, 24.0)
    assert info["fault"].faulty.target_speed == pytest.approx(min(0.1 * 24.0, 3.0))


def test_docs_describe_every_fault_model_in_one_table_row():
    text = (Path(__file__).resolve().parent.parent / "docs" / "faults.md").read_text()
    rows = {tuple(cell.strip() for cell in line.split("|")[1:3]) for line in text.splitlines()}
    assert {tuple(name.split("/")) for name in FAULT_MODELS} <= rows
