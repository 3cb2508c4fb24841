"""ORCA: half-planes and linear programs against hand-worked cases; the monitor adapter."""

from __future__ import annotations

import math

import pytest

from rtaa.assurance import AssuranceLoop
from rtaa.fallback import make_fallback
from rtaa.model.command import Command
from rtaa.model.state import MonitorInput, OtherVehicles
from rtaa.monitor.base import make_monitor
from rtaa.monitor.orca import HalfPlane, OrcaMonitor, orca_half_plane, orca_velocity
from rtaa.spec.mission import Goal, Mission, PlatformLimits, Road, StartState

pytestmark = pytest.mark.compile

approx = pytest.approx


def _closest_approach(position, velocity) -> float:
    """Smallest distance between two agents `position` apart moving at relative `velocity`."""
    speed = math.hypot(*velocity)
    along = (position[0] * velocity[0] + position[1] * velocity[1]) / speed
    return math.hypot(position[0] - along * velocity[0] / speed,
                      position[1] - along * velocity[1] / speed)


def _permitting(point, normal) -> HalfPlane:
    """The half-plane {v : (v − point)·normal ≥ 0}."""
    length = math.hypot(*normal)
    return HalfPlane(point, (normal[1] / length, -normal[0] / length))


# --- half-planes, hand-worked ------------------------------------------------------
# Agent A at the origin; arguments are B's position relative to A, v_A − v_B, the
# combined radius, τ, the time step and v_A.


def test_head_on_agents_each_take_half_the_change_onto_the_velocity_obstacles_leg():
    # A moves +x at 1, B comes from x = 10 at −1, r = 2, τ = 10: the relative velocity
    # (2, 0) lies on the cone's axis; the leg is at asin(0.2) from it, so |u| = 2·0.2
    # = 0.4 along (−0.2, −√0.96), u = (−0.08, −0.4·√0.96) (the tie goes to the right
    # leg, as in RVO2).
    plane_a = orca_half_plane((10.0, 0.0), (2.0, 0.0), 2.0, 10.0, 0.1, (1.0, 0.0))
    plane_b = orca_half_plane((-10.0, 0.0), (-2.0, 0.0), 2.0, 10.0, 0.1, (-1.0, 0.0))
    half_u_y = 0.2 * math.sqrt(0.96)
    assert plane_a.point == approx((0.96, -half_u_y))
    assert plane_a.normal == approx((-0.2, -math.sqrt(0.96)))
    new_a, feasible = orca_velocity([plane_a], (1.0, 0.0), 5.0)
    new_b, _ = orca_velocity([plane_b], (-1.0, 0.0), 5.0)
    assert feasible
    assert new_a == approx((0.96, -half_u_y))
    assert new_b == approx((-0.96, half_u_y))  # B too swerves to its right
    relative = (new_a[0] - new_b[0], new_a[1] - new_b[1])
    assert _closest_approach((10.0, 0.0), relative) == approx(2.0)  # they just graze


def test_static_obstacle_ahead_slows_the_agent_to_reach_it_exactly_at_the_horizon():
    # Obstacle at x = 4, r = 1, τ = 4, A at 0.9 m/s: w = v − p/τ = (−0.1, 0) points back,
    # so the nearest boundary is the cut-off circle (radius r/τ = 0.25): u = (−0.15, 0).
    plane = orca_half_plane((4.0, 0.0), (0.9, 0.0), 1.0, 4.0, 0.1, (0.9, 0.0), responsibility=1)
    assert plane.point == approx((0.75, 0.0))
    assert plane.normal == approx((-1.0, 0.0))
    new, _ = orca_velocity([plane], (0.9, 0.0), 5.0)
    assert new == approx((0.75, 0.0))
    assert (4.0 - 1.0) / new[0] == approx(4.0)  # contact distance 3 m reached at t = τ
    shared = orca_half_plane((4.0, 0.0), (0.9, 0.0), 1.0, 4.0, 0.1, (0.9, 0.0))
    assert orca_velocity([shared], (0.9, 0.0), 5.0)[0] == approx((0.825, 0.0))


def test_crossing_vehicles_move_apart_by_half_of_u_each():
    # A along +x at 1; B from (5, −5) along +y at 1: both reach (5, 0) at t = 5.
    # Relative velocity (1, −1) on the cone's axis, |p| = √50, leg √49 = 7: the leg
    # direction is (−0.6, 0.8) and u = (−0.16, −0.12), |u| = √2·(1/√50) = 0.2.
    plane_a = orca_half_plane((5.0, -5.0), (1.0, -1.0), 1.0, 10.0, 0.1, (1.0, 0.0))
    plane_b = orca_half_plane((-5.0, 5.0), (-1.0, 1.0), 1.0, 10.0, 0.1, (0.0, 1.0))
    assert plane_a.normal == approx((-0.8, -0.6))
    new_a = orca_velocity([plane_a], (1.0, 0.0), 5.0)[0]
    new_b = orca_velocity([plane_b], (0.0, 1.0), 5.0)[0]
    assert new_a == approx((0.92, -0.06))
    assert new_b == approx((0.08, 1.06))
    relative = (new_a[0] - new_b[0], new_a[1] - new_b[1])
    assert _closest_approach((5.0, -5.0), relative) == approx(1.0)


def test_agent_already_outside_the_velocity_obstacle_is_not_constrained():
    # B at (6, 8) with A's own velocity: relative velocity 0, outside the VO; the
    # cut-off circle (centre p/τ = (3, 4), radius 1) is 4 away: u = 4·(0.6, 0.8).
    plane = orca_half_plane((6.0, 8.0), (0.0, 0.0), 2.0, 2.0, 0.1, (1.0, 0.0))
    assert plane.point == approx((2.2, 1.6))
    assert plane.distance((1.0, 0.0)) == approx(2.0)  # v_A inside with slack |u|/2
    new, feasible = orca_velocity([plane], (1.0, 0.0), 5.0)
    assert feasible
    assert new == (1.0, 0.0)


def test_overlapping_agents_are_separated_within_one_time_step():
    # Centres 1 apart, r = 2, at rest, step 0.5: separating at 2 m/s opens the 1 m
    # overlap within the step; A takes half, −1 m/s along −x.
    plane = orca_half_plane((1.0, 0.0), (0.0, 0.0), 2.0, 3.0, 0.5, (0.0, 0.0))
    assert plane.normal == approx((-1.0, 0.0))
    assert plane.point == approx((-1.0, 0.0))


# --- the linear programs, hand-worked ------------------------------------------------


def test_lp_with_one_half_plane_projects_the_preferred_velocity_onto_it():
    x_at_most_1 = _permitting((1.0, 0.0), (-1.0, 0.0))
    assert orca_velocity([x_at_most_1], (2.0, 2.0), 10.0) == ((1.0, 2.0), True)


@pytest.mark.parametrize("reverse", [False, True], ids=["in order", "reversed"])
def test_lp_with_two_half_planes_finds_their_vertex(reverse):
    # min |v − (3, 3)|² s.t. x + y ≤ 2, y ≤ 0.5: KKT at (1.5, 0.5) with multipliers
    # (3, 2) ≥ 0, so the vertex is optimal.
    planes = [_permitting((1.0, 1.0), (-1.0, -1.0)), _permitting((0.0, 0.5), (0.0, -1.0))]
    velocity, feasible = orca_velocity(planes[::-1] if reverse else planes, (3.0, 3.0), 10.0)
    assert feasible
    assert velocity == approx((1.5, 0.5))


def test_lp_caps_the_preferred_velocity_at_the_speed_disc():
    assert orca_velocity([], (3.0, 4.0), 1.0)[0] == approx((0.6, 0.8))


def test_infeasible_lp_minimises_the_largest_violation():
    # x ≥ 1, y ≥ 1, x + y ≤ 0 have no common point; the least violation v = (a, a) has
    # 1 − a = √2·a, a = 1/(1 + √2), violation √2/(1 + √2).
    planes = [
        _permitting((1.0, 0.0), (1.0, 0.0)),
        _permitting((0.0, 1.0), (0.0, 1.0)),
        _permitting((0.0, 0.0), (-1.0, -1.0)),
    ]
    velocity, feasible = orca_velocity(planes, (0.0, 0.0), 10.0)
    a = 1 / (1 + math.sqrt(2))
    assert not feasible
    assert velocity == approx((a, a))
    assert max(-plane.distance(velocity) for plane in planes) == approx(math.sqrt(2) * a)


def test_infeasible_lp_between_opposite_half_planes_splits_the_difference():
    planes = [_permitting((1.0, 0.0), (1.0, 0.0)), _permitting((-1.0, 0.0), (-1.0, 0.0))]
    velocity, feasible = orca_velocity(planes, (0.3, 0.2), 10.0)
    assert not feasible
    assert velocity[0] == approx(0.0, abs=1e-12)  # y is free along the tie


# --- the adapter ---------------------------------------------------------------

MISSION = Mission(
    "orca",
    Road(lanes=3, length=2000.0, speed_limit=30.0),
    StartState(lane=1, position=0.0, speed=25.0),
    Goal(1900.0),
    platform=PlatformLimits(gap=5.0, ttc=1.5, road_margin=0.5),
)
MONITOR = make_monitor("orca", MISSION)


def _ego(speed: float = 25.0, y: float = 4.0, others=(), time: float = 3.0) -> MonitorInput:
    """The ego at x = 100; others as (x, y, speed) driving straight."""
    rows = [(ox, oy, ov, ov, 0.0, round(oy / 4.0)) for ox, oy, ov in others]
    lane = round(y / 4.0)
    return MonitorInput(
        time=time, fuel=0.1, x=100.0, y=y, heading=0.0, speed=speed, lane=lane,
        target_lane=lane, target_speed=speed, others=OtherVehicles.from_rows(rows),
        visited=frozenset(), goal_reached=False,
    )


def test_orca_is_registered_with_the_platform_horizon():
    assert isinstance(MONITOR, OrcaMonitor)
    assert MONITOR.time_horizon == 2.0  # max(platform.ttc = 1.5 s, 2 s)


def test_accepts_the_nominal_command_on_a_free_road():
    decision = MONITOR.decide(_ego(), Command(1, 27.0))
    assert decision.accepted
    assert decision.replacement is None


def test_rejects_closing_on_a_slower_leader_and_lowers_the_target_speed():
    decision = MONITOR.decide(_ego(others=[(115.0, 4.0, 15.0)]), Command(1, 25.0))
    assert not decision.accepted
    assert decision.violation is not None and decision.violation.predicate == "orca"
    assert decision.replacement is not None
    assert decision.replacement.target_lane == 1
    assert decision.replacement.target_speed < 25.0


def test_accepts_passing_a_slower_vehicle_one_lane_over():
    decision = MONITOR.decide(_ego(others=[(104.0, 8.0, 15.0)]), Command(1, 25.0))
    assert decision.accepted


def test_keeps_the_current_lane_when_a_lane_change_would_hit_a_vehicle_alongside():
    decision = MONITOR.decide(_ego(others=[(100.0, 8.0, 25.0)]), Command(2, 25.0))
    assert not decision.accepted
    assert decision.replacement == Command(1, 25.0)


def test_accepts_a_lane_change_into_a_free_lane():
    assert MONITOR.decide(_ego(others=[(180.0, 8.0, 25.0)]), Command(2, 25.0)).accepted


def test_accepts_finishing_a_lane_change_past_the_lane_boundary():
    # y = 6.5: lane 2 is nearest; the tracking law still moves 2.5 m/s toward its centre.
    assert MONITOR.decide(_ego(y=6.5), Command(2, 25.0)).accepted


def test_moves_to_the_free_neighbouring_lane_when_boxed_in_by_leader_and_follower():
    others = [(115.0, 4.0, 15.0), (85.0, 4.0, 30.0)]
    decision = MONITOR.decide(_ego(others=others), Command(1, 25.0))
    assert not decision.accepted
    assert decision.replacement is not None and decision.replacement.target_lane in (0, 2)


def test_clips_a_target_speed_above_the_speed_limit():
    decision = MONITOR.decide(_ego(), Command(1, 34.0))
    assert not decision.accepted
    assert decision.replacement == Command(1, 30.0)
    assert decision.violation is not None and decision.violation.predicate == "speed_limit"


def test_rejects_a_target_lane_off_the_road_as_input():
    # A lane the road does not have is malformed input (issue 12), not a command
    # to correct: rejected with an "input" violation, braking in the ego's lane.
    decision = MONITOR.decide(_ego(y=8.0), Command(3, 25.0))
    assert not decision.accepted
    assert decision.violation is not None and decision.violation.region == "input"
    assert decision.replacement is None  # the loop runs the emergency law on input


def test_rejects_non_finite_input_without_a_replacement_and_the_loop_brakes():
    broken = _ego(others=[(130.0, 4.0, math.nan)])
    decision = MONITOR.decide(broken, Command(1, 25.0))
    assert not decision.accepted and decision.replacement is None
    assert decision.violation is not None and decision.violation.region == "input"
    step = AssuranceLoop(MONITOR, make_fallback("conservative", MISSION)).step(
        broken, Command(1, 25.0)
    )
    assert step.emergency and step.cause == "non-finite input"
    assert step.command == Command(1, 0.0)  # the emergency law: the lane kept, speed 0


def test_the_loop_runs_orcas_adjusted_command_instead_of_a_fallback():
    closing = _ego(others=[(115.0, 4.0, 15.0)])
    step = AssuranceLoop(MONITOR, make_fallback("conservative", MISSION)).step(
        closing, Command(1, 25.0)
    )
    assert step.source == "replacement" and not step.emergency and step.fallback is None
    assert step.command == MONITOR.decide(closing, Command(1, 25.0)).replacement
