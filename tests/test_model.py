"""The vehicle model on its own: CasADi against the numpy reference, the hot path, geometry."""

from __future__ import annotations

import dataclasses
import functools
import math

import casadi as ca
import numpy as np
import pytest
from branches import ran, requires
from hypothesis import given
from hypothesis import strategies as st

from rtaa.model import (
    BicycleParams,
    FuelModel,
    ModelConfig,
    SuccessorPredictor,
    TrackingGains,
    VehicleModel,
    frames_per_period,
    gap,
    road_margin,
    tracking,
    tracking_controls,
    ttc,
)
from rtaa.model.reference import reference_frame, reference_step, reference_successors
from rtaa.spec.mission import VehicleParams

FUEL = FuelModel.of(VehicleParams())
"""The documented fuel model (its constants' one definition is `VehicleParams`)."""
MODEL = VehicleModel(ModelConfig(fuel=FUEL))

states = st.tuples(
    st.floats(0, 2000),  # x
    st.floats(-3, 15),  # y: all of a 4-lane road and beyond its edges
    st.floats(-1.0, 1.0),  # heading
    st.floats(-2, 45),  # speed: through 0 (not_zero) and past MAX_SPEED (limiting)
    st.floats(0, 3),  # fuel used
).map(np.array)
commands = st.tuples(st.integers(-1, 4), st.floats(0, 45)).map(lambda c: np.array(c, float))


def _call(function, *args) -> np.ndarray:
    return np.array(function(*args)).T


# --- CasADi against the numpy reference -------------------------------------


@requires("lane off the road", "speed beyond the limit")
@given(state=states, command=commands)
def test_casadi_step_agrees_with_numpy_reference_to_1e9(state, command):
    if not 0 <= command[0] <= 3:
        ran("lane off the road")
    if command[1] > MODEL.config.bicycle.max_speed:
        ran("speed beyond the limit")
    casadi_next = np.array(MODEL.step(state, command)).ravel()
    numpy_next = reference_step(state, command, MODEL.config)[0]
    np.testing.assert_allclose(casadi_next, numpy_next, rtol=0, atol=1e-9)


@given(state=states, command=commands)
def test_casadi_frame_controls_agree_with_numpy_reference(state, command):
    after, controls = MODEL.frame(state, command)
    ref_after, ref_controls = reference_frame(state, command, MODEL.config)
    np.testing.assert_allclose(np.array(controls).ravel(), ref_controls[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(after).ravel(), ref_after[0], rtol=0, atol=1e-12)


def test_steering_saturates_at_max_steering_when_far_from_target_lane_at_low_speed():
    _after, controls = MODEL.frame(np.array([0, 0, 0, 2.0, 0]), np.array([3, 2.0]))
    assert float(controls[1]) == pytest.approx(math.pi / 3)


# The frame advances with sin β taken from the commanded slip; the bicycle under the
# frame's own reported steering takes the long way (steering → tan → arctan → sin).
# Low speeds far from the target lane saturate the slip (|z| = 1) and the steering.
steering_limits = st.sampled_from([math.pi / 3, 0.3, math.pi / 2, 2.0])


@given(state=states, command=commands, max_steering=steering_limits)
def test_frame_next_state_is_the_bicycle_under_the_frames_own_controls(
    state, command, max_steering
):
    model = _model_with_max_steering(max_steering)
    after, controls = model.frame(state, command)
    through_steering = model.bicycle(state, controls)
    np.testing.assert_allclose(
        np.array(after).ravel(), np.array(through_steering).ravel(), rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("max_steering", [math.pi / 3, math.pi / 2, 2.0])
@pytest.mark.parametrize("speed", [0.0, 0.5, -0.5])
def test_saturated_slip_turns_the_heading_at_the_full_steering_rate(max_steering, speed):
    # Three lanes to go at (nearly) no speed: z = ±1, the steering at its limit.
    model = _model_with_max_steering(max_steering)
    after, controls = model.frame(np.array([0, 0, 0, speed, 0]), np.array([3, 0.0]))
    steering = float(controls[1])
    assert abs(steering) == pytest.approx(min(max_steering, math.pi / 2))
    slip = math.atan(math.tan(steering) / 2)
    heading_rate = speed * math.sin(slip) / (model.config.bicycle.length / 2)
    assert float(after[2]) == pytest.approx(heading_rate * model.config.frame_dt, abs=1e-15)


def test_max_slip_sine_is_the_bicycles_slip_at_full_steering_and_1_past_a_right_angle():
    assert TrackingGains().max_slip_sine == pytest.approx(
        math.sin(math.atan(math.tan(math.pi / 3) / 2)), rel=1e-15
    )
    assert TrackingGains(max_steering=math.pi / 2).max_slip_sine == 1.0
    assert TrackingGains(max_steering=2.0).max_slip_sine == 1.0


@functools.cache
def _model_with_max_steering(max_steering: float) -> VehicleModel:
    return VehicleModel(ModelConfig(gains=TrackingGains(max_steering=max_steering)))


def test_rollout_column_k_is_the_state_after_k_plus_1_steps():
    state = np.array([10.0, 4.0, 0.0, 25.0, 0.0])
    plan = np.array([[1, 25], [2, 30], [2, 30], [0, 15]], float)
    successors = _call(MODEL.rollout(4), state, plan.T)
    after = state
    for k, command in enumerate(plan):
        after = np.array(MODEL.step(after, command)).ravel()
        np.testing.assert_allclose(successors[k], after, rtol=0, atol=1e-12)


def test_speed_above_max_speed_is_pulled_back_towards_max_speed():
    start = np.array([0.0, 0.0, 0.0, 45.0, 0.0])
    successors = _call(MODEL.successors(3), start, np.array([0, 50.0]))
    speeds = successors[:, 3]
    assert np.all(np.diff(speeds) < 0) and np.all(speeds > 40.0)
    assert speeds[-1] < 40.0 + 5.0 * math.exp(-2.0)


def test_successor_functions_are_built_once_per_horizon_and_candidate_count():
    assert MODEL.successors(4, 8) is MODEL.successors(4, 8)
    assert MODEL.rollout(4) is MODEL.rollout(4)
    assert MODEL.successors(4, 8) is not MODEL.successors(4, 4)


def test_rejects_horizon_below_one():
    with pytest.raises(ValueError, match="horizon must be ≥ 1"):
        MODEL.successors(0)


# --- fuel ---------------------------------------------------------------------


def test_fuel_model_of_vehicle_params_takes_its_constants():
    params = VehicleParams(fuel_idle=1e-4, fuel_per_metre=2e-5, fuel_drag=3e-8, fuel_accel=4e-5)
    fuel = FuelModel.of(params)
    assert (fuel.idle, fuel.per_metre, fuel.drag, fuel.accel) == (1e-4, 2e-5, 3e-8, 4e-5)


def test_model_without_fuel_model_holds_the_fuel_state():
    state = np.array([0.0, 4.0, 0.0, 25.0, 0.7])
    after = np.array(VehicleModel().step(state, [1, 25.0])).ravel()
    assert after[4] == 0.7


@requires("accelerating", "reversing")
@given(speed=st.floats(-5, 45), accel=st.floats(-8, 8))
def test_fuel_rate_equals_vehicle_params_fuel_rate(speed, accel):
    if speed > 0 and accel > 0:
        ran("accelerating")
    if speed < 0:
        ran("reversing")
    assert float(FUEL.rate(speed, accel)) == pytest.approx(
        VehicleParams().fuel_rate(speed, accel), rel=1e-12, abs=1e-15
    )


def test_cruising_uses_fuel_at_the_cruise_rate_times_the_time():
    cruise = np.array([0.0, 4.0, 0.0, 25.0, 0.0])
    successors = _call(MODEL.successors(4), cruise, np.array([1, 25.0]))
    expected = VehicleParams().fuel_rate(25.0, 0.0) * np.arange(1, 5) * MODEL.config.step_duration
    np.testing.assert_allclose(successors[:, 4], expected, rtol=1e-12)


def test_braking_costs_no_more_than_idling_plus_rolling():
    start = np.array([0.0, 4.0, 0.0, 25.0, 0.0])
    braking = _call(MODEL.successors(1), start, np.array([1, 10.0]))[0, 4]
    cruising = _call(MODEL.successors(1), start, np.array([1, 25.0]))[0, 4]
    assert 0 < braking < cruising


# --- the hot path -------------------------------------------------------------


@pytest.mark.parametrize("jit", [False, True], ids=["vm", "compiled"])
def test_predictor_matches_reference_for_every_candidate(jit):
    predictor = SuccessorPredictor(MODEL, horizon=4, candidates=8, jit=jit)
    state = np.array([100.0, 4.3, 0.02, 24.0, 0.1])
    candidates = np.array([[lane, speed] for lane in (0, 1, 2, 3) for speed in (15.0, 32.0)])
    predicted = predictor.predict(state, candidates)
    expected = reference_successors(np.tile(state, (8, 1)), candidates, 4, MODEL.config)
    assert predicted.shape == (8, 4, 5)
    np.testing.assert_allclose(predicted, expected, rtol=0, atol=1e-9)


def test_predictor_overwrites_its_output_on_the_next_call():
    predictor = SuccessorPredictor(MODEL, horizon=2)
    first = predictor.predict([0, 0, 0, 20.0, 0], [0, 20.0])
    kept = first.copy()
    second = predictor.predict([0, 0, 0, 30.0, 0], [0, 30.0])
    assert second is first and not np.allclose(kept, second)


def test_predictor_rejects_commands_of_the_wrong_count():
    predictor = SuccessorPredictor(MODEL, horizon=2, candidates=8)
    with pytest.raises(ValueError):
        predictor.predict([0, 0, 0, 20.0, 0], np.zeros((3, 2)))


# --- configuration ------------------------------------------------------------


def test_frames_per_period_is_frequency_times_period():
    assert frames_per_period(15, 1.0) == 15
    assert frames_per_period(15, 0.2) == 3
    assert frames_per_period(10, 0.3) == 3  # 10 // (1 / 0.3) would give 2
    assert ModelConfig.from_simulation(15, 0.2).step_duration == pytest.approx(0.2)


@pytest.mark.parametrize("period", [0.05, 0.25])
def test_rejects_decision_period_that_is_not_a_whole_number_of_frames(period):
    with pytest.raises(ValueError, match="not a whole number"):
        frames_per_period(15, period)


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: ModelConfig(frame_dt=0.0), "frame duration"),
        (lambda: ModelConfig(frames_per_step=0), "frames per step"),
        (lambda: ModelConfig(lane_width=-1.0), "lane width"),
        (lambda: BicycleParams(min_speed=50.0), "speed limits are inverted"),
        (lambda: TrackingGains(tau_acc=0.0), "tau_acc"),
        (lambda: dataclasses.replace(FUEL, drag=-1.0), "drag"),
    ],
)
def test_rejects_invalid_configuration(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_lane_width_moves_the_target_lane_centre():
    narrow = VehicleModel(ModelConfig(lane_width=3.5))
    final = _call(narrow.successors(6), np.array([0, 0, 0, 25.0, 0]), np.array([2, 25.0]))[-1]
    assert final[1] == pytest.approx(7.0, abs=1e-3)


# --- platform geometry --------------------------------------------------------


def test_gap_is_zero_when_footprints_overlap_and_euclidean_between_corners():
    assert gap(0.0, 0.0, [4.0], [1.0], 5.0, 2.0) == 0.0
    assert gap(0.0, 0.0, [8.0], [0.0], 5.0, 2.0) == pytest.approx(3.0)
    assert gap(0.0, 0.0, [0.0], [4.0], 5.0, 2.0) == pytest.approx(2.0)
    assert gap(0.0, 0.0, [8.0, 30.0], [6.0, 0.0], 5.0, 2.0) == pytest.approx(5.0)


def test_gap_is_infinite_without_other_vehicles():
    assert gap(0.0, 0.0, [], [], 5.0, 2.0) == math.inf


@requires("overlapping", "apart")
@given(dx=st.floats(-20, 20), dy=st.floats(-10, 10))
def test_gap_is_zero_exactly_when_footprints_overlap(dx, dy):
    overlapping = abs(dx) <= 5.0 and abs(dy) <= 2.0
    ran("overlapping" if overlapping else "apart")
    distance = gap(0.0, 0.0, [dx], [dy], 5.0, 2.0)
    assert (distance == 0.0) == overlapping
    assert distance <= math.hypot(dx, dy)


def test_gap_broadcasts_over_successors_of_candidates():
    ego_x = np.array([[0.0, 10.0, 20.0], [0.0, 5.0, 10.0]])
    distances = gap(ego_x, np.zeros((2, 3)), [30.0], [0.0], 5.0, 2.0)
    np.testing.assert_allclose(distances, [[25.0, 15.0, 5.0], [25.0, 20.0, 15.0]])


def test_ttc_to_closing_vehicle_ahead_in_lane_is_headway_over_closing_speed():
    assert ttc(0.0, 30.0, 1, [25.0], [4.5], [20.0], 5.0, 2.0, 4.0) == pytest.approx(2.0)


def test_ttc_is_infinite_when_the_vehicle_ahead_is_not_closing():
    assert ttc(0.0, 20.0, 1, [25.0], [4.0], [25.0], 5.0, 2.0, 4.0) == math.inf


def test_ttc_ignores_vehicles_behind_and_in_other_lanes():
    others = ([-20.0, 25.0], [4.0, 8.0], [40.0, 0.0])
    assert ttc(0.0, 30.0, 1, *others, 5.0, 2.0, 4.0) == math.inf


def test_ttc_counts_the_target_lane_during_a_lane_change():
    others = ([25.0], [8.0], [20.0])
    assert ttc(0.0, 30.0, 1, *others, 5.0, 2.0, 4.0, target_lane=2) == pytest.approx(2.0)


def test_ttc_counts_a_vehicle_straddling_into_the_lane_band():
    # Centre 2.9 m from lane 1's centre: its 2 m wide footprint reaches 1.9 m, inside the band.
    assert ttc(0.0, 30.0, 1, [25.0], [6.9], [20.0], 5.0, 2.0, 4.0) == pytest.approx(2.0)
    assert ttc(0.0, 30.0, 1, [25.0], [7.1], [20.0], 5.0, 2.0, 4.0) == math.inf


def test_ttc_looks_at_the_nearest_vehicle_ahead_only():
    others = ([25.0, 15.0], [4.0, 4.0], [0.0, 30.0])
    assert ttc(0.0, 30.0, 1, *others, 5.0, 2.0, 4.0) == math.inf


def test_ttc_is_zero_when_closing_footprints_already_touch():
    assert ttc(0.0, 30.0, 1, [4.0], [4.0], [20.0], 5.0, 2.0, 4.0) == 0.0


def test_ttc_broadcasts_over_successors():
    ego_x, ego_speed = np.array([0.0, 5.0]), np.array([30.0, 30.0])
    values = ttc(ego_x, ego_speed, 1, [25.0], [4.0], [20.0], 5.0, 2.0, 4.0)
    np.testing.assert_allclose(values, [2.0, 1.5])


def test_ttc_is_infinite_without_other_vehicles():
    assert ttc(0.0, 30.0, 1, [], [], [], 5.0, 2.0, 4.0) == math.inf


def test_road_margin_is_distance_from_footprint_side_to_nearer_edge():
    assert road_margin(0.0, 2.0, 4.0, 4) == pytest.approx(1.0)
    assert road_margin(5.0, 2.0, 4.0, 4) == pytest.approx(6.0)
    assert road_margin(12.0, 2.0, 4.0, 4) == pytest.approx(1.0)


def test_road_margin_is_negative_when_the_footprint_leaves_the_road():
    assert road_margin(-2.5, 2.0, 4.0, 4) == pytest.approx(-1.5)
    np.testing.assert_allclose(road_margin(np.array([14.0, 6.0]), 2.0, 4.0, 4), [-1.0, 7.0])


@requires("clipped", "within the bound")
@given(st.floats(-2.0, 2.0) | st.sampled_from([
    math.sin(math.pi / 4), math.nextafter(math.sin(math.pi / 4), 1.0), 1.0, -1.0,
    -math.sin(math.pi / 4), math.nextafter(-math.sin(math.pi / 4), -1.0),
]))
def test_heading_reference_equals_highway_env_and_has_a_finite_derivative(ratio):
    """The tracking law clips the ratio v_lat / v to ±_HEADING_SINE before arcsin (so the
    OCP fallback's derivatives stay finite): the heading reference is highway-env's
    clip(arcsin(clip(u, ±1)), ±π/4) exactly, for every u, and the law's derivative is
    finite."""
    bound = tracking._HEADING_SINE
    ran("clipped" if abs(ratio) > bound else "within the bound")
    ours = np.clip(np.arcsin(np.clip(ratio, -bound, bound)), -np.pi / 4, np.pi / 4)
    highway_env = np.clip(np.arcsin(np.clip(ratio, -1, 1)), -np.pi / 4, np.pi / 4)
    assert ours == highway_env
    u = ca.SX.sym("u")
    gains = TrackingGains()
    # y = 0, v = 1, target_y = u·τ_lat: the lateral speed command is u.
    tracked = tracking_controls(ca.vertcat(0, 0, 0, 1, 0), u * gains.tau_lateral, 1, gains, 5.0)
    derivative = ca.Function("d", [u], [ca.jacobian(tracked.slip_sine, u)])
    assert math.isfinite(float(derivative(ratio)))
