"""RSS's safe longitudinal distance (`rtaa.model.rss`): closed forms, the CasADi twin,
the ego's response against highway-env, and Intel's ad-rss as the reference.

The differential test needs the optional extra (`pip install 'rtaa[rss]'`, or
`make test-rss`) and is skipped without it. Tolerance against ad-rss: 1e-12
relative plus 1e-12 m absolute; both compute Definition 1 in double precision
in a different order, and the largest difference measured over 3,000 random
situations was 6e-14 relative.
"""

from __future__ import annotations

import math
import warnings
from types import ModuleType

import casadi as ca
import numpy as np
import pytest
from highway_env.vehicle.controller import ControlledVehicle
from shared import SPECS

from rtaa.model.reachable import TRAFFIC_MODELS
from rtaa.model.rss import RssParams, ego_response, rss_distance, safe_longitudinal_distance
from rtaa.model.tracking import TrackingGains
from rtaa.sim.world import build_road, highway_config, place_ego
from rtaa.spec.compile import load_mission

pytestmark = pytest.mark.sim

SITUATIONS = 2_000
RTOL, ATOL = 1e-12, 1e-12

Array = np.ndarray


def situations(n: int, seed: int) -> dict[str, Array]:
    """n random same-direction situations: speeds (m/s), ρ (s), a, b_min, b_max (m/s²).

    Every tenth rear vehicle does not accelerate during ρ, every seventh stands
    still, every eleventh front vehicle stands still, so that the edges are drawn
    too. ρ > 0 because ad-rss refuses a response time of 0.
    """
    rng = np.random.default_rng(seed)
    index = np.arange(n)
    return {
        "v_rear": np.where(index % 7 == 0, 0.0, rng.uniform(0.0, 50.0, n)),
        "v_front": np.where(index % 11 == 0, 0.0, rng.uniform(0.0, 50.0, n)),
        "response_time": rng.uniform(0.01, 3.0, n),
        "max_acceleration": np.where(index % 10 == 0, 0.0, rng.uniform(0.0, 8.0, n)),
        "min_braking": rng.uniform(0.5, 10.0, n),
        "max_braking": rng.uniform(0.5, 12.0, n),
    }


def d_min_of(s: dict[str, Array]) -> Array:
    """`rss_distance` (numpy) of every situation of `s`."""
    return rss_distance(s["v_rear"], s["v_front"], s["response_time"], s["max_acceleration"],
                        s["min_braking"], s["max_braking"])


def by_definition(s: dict[str, Array]) -> Array:
    """Definition 1 typed out term by term, independently of `rss_distance`."""
    rho, a = s["response_time"], s["max_acceleration"]
    rear = (s["v_rear"] * rho + a * rho**2 / 2
            + (s["v_rear"] + rho * a) ** 2 / (2 * s["min_braking"]))
    return np.maximum(rear - s["v_front"] ** 2 / (2 * s["max_braking"]), 0.0)


# --- closed forms ---------------------------------------------------------------


def test_random_situations_match_definition_1_term_by_term():
    s = situations(SITUATIONS, seed=1)
    np.testing.assert_allclose(d_min_of(s), by_definition(s), rtol=RTOL, atol=ATOL)


def test_zero_response_time_leaves_the_difference_of_the_braking_distances_clipped_at_zero():
    s = situations(SITUATIONS, seed=2)
    s["response_time"] = np.zeros(SITUATIONS)
    expected = np.maximum(
        s["v_rear"] ** 2 / (2 * s["min_braking"]) - s["v_front"] ** 2 / (2 * s["max_braking"]),
        0.0,
    )
    d_min = d_min_of(s)
    np.testing.assert_allclose(d_min, expected, rtol=RTOL, atol=ATOL)
    # Both branches of the clip were drawn.
    assert np.count_nonzero(d_min == 0) > SITUATIONS // 10
    assert np.count_nonzero(d_min > 0) > SITUATIONS // 10


def test_infinite_min_braking_drops_the_rear_vehicles_braking_term():
    s = situations(SITUATIONS, seed=3)
    s["min_braking"] = np.full(SITUATIONS, math.inf)
    rho, a = s["response_time"], s["max_acceleration"]
    expected = np.maximum(
        s["v_rear"] * rho + a * rho**2 / 2 - s["v_front"] ** 2 / (2 * s["max_braking"]), 0.0
    )
    np.testing.assert_allclose(d_min_of(s), expected, rtol=RTOL, atol=ATOL)


def test_a_faster_front_vehicle_never_needs_more_distance_and_d_min_is_never_negative():
    s = situations(SITUATIONS, seed=4)
    d_min = d_min_of(s)
    faster = dict(s, v_front=s["v_front"] + 1.0)
    assert np.all(d_min >= 0)
    assert np.all(d_min_of(faster) <= d_min)


def test_scalar_calls_with_rss_params_equal_the_broadcast_array_call():
    s = situations(200, seed=5)
    arrays = d_min_of(s)
    for i in range(200):
        params = RssParams(s["response_time"][i], s["max_acceleration"][i],
                           s["min_braking"][i], s["max_braking"][i])
        scalar = safe_longitudinal_distance(s["v_rear"][i], s["v_front"][i], params)
        assert float(scalar) == arrays[i]


def test_casadi_backend_equals_the_numpy_one_on_random_situations():
    s = situations(SITUATIONS, seed=6)
    names = list(s)
    symbols = [ca.SX.sym(name) for name in names]
    v_rear, v_front, rho, a, b_min, b_max = symbols
    d_min = ca.Function("rss_distance", symbols,
                        [rss_distance(v_rear, v_front, rho, a, b_min, b_max, backend=ca)])
    values = np.asarray(d_min.map(SITUATIONS)(*(s[name][None, :] for name in names))).ravel()
    np.testing.assert_allclose(values, d_min_of(s), rtol=RTOL, atol=ATOL)


def test_casadi_backend_with_the_egos_response_equals_the_numpy_one():
    # As the kernel builds it: numbers for ρ, a, b_min = inf and b_max, symbols for speeds.
    params = TRAFFIC_MODELS["rss"].ego_response(TrackingGains().tau_acc)
    assert params is not None
    v_rear, v_front = ca.SX.sym("v_rear"), ca.SX.sym("v_front")
    d_min = ca.Function("d_min", [v_rear, v_front],
                        [safe_longitudinal_distance(v_rear, v_front, params, backend=ca)])
    s = situations(SITUATIONS, seed=7)
    values = np.asarray(d_min.map(SITUATIONS)(s["v_rear"][None, :], s["v_front"][None, :]))
    expected = safe_longitudinal_distance(s["v_rear"], s["v_front"], params)
    np.testing.assert_allclose(values.ravel(), expected, rtol=RTOL, atol=ATOL)


def test_ego_response_is_exactly_tau_acc_times_speed_behind_a_standing_vehicle():
    tau = TrackingGains().tau_acc
    params = ego_response(tau, front_braking=6.0)
    assert (params.response_time, params.max_acceleration) == (tau, 0.0)
    assert params.min_braking == math.inf and params.max_braking == 6.0
    speeds = np.linspace(0.0, 40.0, 401)
    # Exactly, not approximately: the extra terms are floating-point zeros.
    np.testing.assert_array_equal(safe_longitudinal_distance(speeds, 0.0, params), tau * speeds)


def test_rss_params_reject_what_definition_1_cannot_use():
    with pytest.raises(ValueError, match="response_time"):
        RssParams(-0.1, 0.0, 4.0, 6.0)
    with pytest.raises(ValueError, match="max_acceleration"):
        RssParams(0.5, math.nan, 4.0, 6.0)
    with pytest.raises(ValueError, match="min_braking"):
        RssParams(0.5, 0.0, 0.0, 6.0)
    with pytest.raises(ValueError, match="max_braking"):
        RssParams(0.5, 0.0, 4.0, math.inf)


# --- the ego's response against highway-env ---------------------------------------

STOPPING_TOLERANCE = 1e-9
"""m per m/s of initial speed: after 30 s at 15 Hz the geometric series' remainder is
τ·v·(8/9)^450 ≈ 1e-23·τ·v, so what is left is the rounding of 450 additions."""


@pytest.mark.parametrize("speed", [0.0, 0.5, 5.0, 12.0, 22.0, 30.0, 40.0])
def test_highway_env_ego_braking_to_standstill_stops_within_tau_acc_times_speed(speed):
    """A real highway-env `ControlledVehicle`, placed as rtaa's world places the ego,
    tracks target speed 0 on a straight road at 15 Hz for 30 s."""
    mission = load_mission(SPECS / "adjacent_early.mission")
    config = highway_config(mission) | {"initial_speed": speed, "road_length": 2000.0}
    assert config["simulation_frequency"] == 15
    road = build_road(config, np.random.default_rng(0))
    ego = place_ego(road, config)
    ego.target_speed = 0.0
    tau = TrackingGains().tau_acc
    assert tau == ControlledVehicle.TAU_ACC
    (x0, y0), dt = ego.position.copy(), 1 / config["simulation_frequency"]
    for _ in range(30 * 15):
        road.act()
        road.step(dt)
    stopped = float(ego.position[0] - x0)
    assert abs(ego.speed) < 1e-12 * max(speed, 1.0)
    assert stopped == pytest.approx(tau * speed, abs=STOPPING_TOLERANCE * max(speed, 1.0))
    assert stopped <= tau * speed + STOPPING_TOLERANCE * speed  # never past it, up to rounding
    assert ego.position[1] == y0 and ego.heading == 0.0  # straight in its lane throughout


# --- Intel's ad-rss, the reference implementation ------------------------------------

AD_RSS_MISSING = "needs Intel's ad-rss (the optional extra: pip install 'rtaa[rss]', make test-rss)"


def _ad_rss() -> ModuleType:
    with warnings.catch_warnings():
        # ad_rss and ad_physics both register one boost.python converter; harmless.
        warnings.simplefilter("ignore", RuntimeWarning)
        return pytest.importorskip("ad_rss", reason=AD_RSS_MISSING)


def _dynamics(ad: ModuleType, response_time: float, accel_max: float, brake_min: float,
              brake_max: float) -> object:
    """An `ad.rss.world.RssDynamics` with every field set (ad-rss refuses, logging
    "invalid member", when one is left at its NaN default), accelerations in ad-rss's
    signs (braking negative). Lateral and unstructured values are CARLA's defaults;
    Definition 1 does not read them."""
    physics, world = ad.physics, ad.rss.world
    d = world.RssDynamics()
    d.alpha_lon.accel_max = physics.Acceleration(accel_max)
    d.alpha_lon.brake_max = physics.Acceleration(-brake_max)
    d.alpha_lon.brake_min = physics.Acceleration(-brake_min)
    d.alpha_lon.brake_min_correct = physics.Acceleration(-brake_min)
    d.alpha_lat.accel_max = physics.Acceleration(0.2)
    d.alpha_lat.brake_min = physics.Acceleration(-0.8)
    d.lateral_fluctuation_margin = physics.Distance(0.0)
    d.response_time = physics.Duration(response_time)
    # Above every speed the rear reaches (50 + 3·8 m/s): Definition 1 has no speed cap.
    d.max_speed_on_acceleration = physics.Speed(100.0)
    # ad-rss adds this margin to d_min; Definition 1 has none.
    d.min_longitudinal_safety_distance = physics.Distance(0.0)
    u = d.unstructured_settings
    u.pedestrian_turning_radius = physics.Distance(2.0)
    u.drive_away_max_angle = physics.Angle(2.4)
    u.vehicle_yaw_rate_change = physics.AngularAcceleration(0.3)
    u.vehicle_min_radius = physics.Distance(3.5)
    u.vehicle_trajectory_calculation_step = physics.Duration(0.2)
    for steps in (
        "vehicle_front_intermediate_yaw_rate_change_ratio_steps",
        "vehicle_back_intermediate_yaw_rate_change_ratio_steps",
        "vehicle_brake_intermediate_acceleration_steps",
        "vehicle_continue_forward_intermediate_acceleration_steps",
        "vehicle_continue_forward_intermediate_yaw_rate_change_ratio_steps",
        "pedestrian_continue_forward_intermediate_heading_change_ratio_steps",
        "pedestrian_continue_forward_intermediate_acceleration_steps",
        "pedestrian_brake_intermediate_acceleration_steps",
        "pedestrian_front_intermediate_heading_change_ratio_steps",
        "pedestrian_back_intermediate_heading_change_ratio_steps",
    ):
        setattr(u, steps, 1)
    return d


def _vehicle(ad: ModuleType, speed: float, dynamics: object) -> object:
    """An `ad.rss.core.RelativeObjectState` of a vehicle driving at `speed` (m/s)
    along its lane, every field set."""
    physics = ad.physics
    o = ad.rss.core.RelativeObjectState()
    o.object_type = ad.rss.world.ObjectType.OtherVehicle
    o.dynamics = dynamics
    s = o.structured_object_state
    s.velocity.speed_lon_min = physics.Speed(speed)
    s.velocity.speed_lon_max = physics.Speed(speed)
    s.velocity.speed_lat_min = physics.Speed(0.0)
    s.velocity.speed_lat_max = physics.Speed(0.0)
    # Their default, 1e9 m, is outside their own valid range (≤ 1e4 m).
    s.distance_to_enter_intersection = physics.Distance(1000.0)
    s.distance_to_leave_intersection = physics.Distance(1000.0)
    u = o.unstructured_object_state
    u.yaw = physics.Angle(0.0)
    u.yaw_rate = physics.AngularVelocity(0.0)
    u.steering_angle = physics.Angle(0.0)
    u.dimension.length = physics.Distance(5.0)
    u.dimension.width = physics.Distance(2.0)
    u.center_point.x = physics.Distance(0.0)
    u.center_point.y = physics.Distance(0.0)
    u.speed_range.minimum = physics.Speed(speed)
    u.speed_range.maximum = physics.Speed(speed)
    return o


def ad_rss_distance(ad: ModuleType, v_rear: float, v_front: float, params: RssParams) -> float:
    """ad-rss's `calculateSafeLongitudinalDistanceSameDirection`, m.

    The rear (following) vehicle carries ρ, a and b_min; the front (leading) one
    b_max. ad-rss requires brake_max ≤ brake_min of each vehicle's own dynamics, so
    the rear's unused brake_max is 100 m/s² and the front's unused brake_min its b_max.
    """
    rear = _vehicle(ad, v_rear, _dynamics(
        ad, params.response_time, params.max_acceleration, params.min_braking, 100.0))
    front = _vehicle(ad, v_front, _dynamics(ad, 1.0, 0.0, params.max_braking, params.max_braking))
    distance = ad.physics.Distance(0.0)
    valid = ad.rss.structured.calculateSafeLongitudinalDistanceSameDirection(front, rear, distance)
    assert valid, "ad-rss refused the situation (see the 'invalid member' line it logged)"
    return float(distance.mDistance)


@pytest.mark.rss
def test_safe_longitudinal_distance_equals_ad_rss_on_random_situations():
    ad = _ad_rss()
    s = situations(SITUATIONS, seed=8)
    ours, theirs = np.empty(SITUATIONS), np.empty(SITUATIONS)
    for i in range(SITUATIONS):
        params = RssParams(s["response_time"][i], s["max_acceleration"][i],
                           s["min_braking"][i], s["max_braking"][i])
        ours[i] = safe_longitudinal_distance(s["v_rear"][i], s["v_front"][i], params)
        theirs[i] = ad_rss_distance(ad, s["v_rear"][i], s["v_front"][i], params)
    np.testing.assert_allclose(ours, theirs, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(d_min_of(s), theirs, rtol=RTOL, atol=ATOL)
    # Both sides of the clip at 0, and the a = 0 and standstill edges, were compared.
    assert np.count_nonzero(theirs == 0) > SITUATIONS // 10
    assert np.count_nonzero(theirs > 0) > SITUATIONS // 10
    assert np.count_nonzero((s["max_acceleration"] == 0) & (theirs > 0)) > 0
    assert np.count_nonzero((s["v_rear"] == 0) | (s["v_front"] == 0)) > SITUATIONS // 10


@pytest.mark.rss
def test_egos_response_equals_ad_rss_less_the_rear_braking_term_ad_rss_cannot_drop():
    """ad-rss cannot take b_min = ∞; with b_min finite its d_min exceeds the ego's by
    exactly the rear's braking term v²/(2·b_min) wherever neither is clipped."""
    ad = _ad_rss()
    tau = TrackingGains().tau_acc
    ego = TRAFFIC_MODELS["rss"].ego_response(tau)
    assert ego is not None
    rng = np.random.default_rng(9)
    compared = 0
    for v_rear, v_front in rng.uniform(0.0, 40.0, (300, 2)):
        finite = RssParams(ego.response_time, 0.0, 8.0, ego.max_braking)
        theirs = ad_rss_distance(ad, v_rear, v_front, finite)
        ours = float(safe_longitudinal_distance(v_rear, v_front, ego))
        if ours > 0:
            assert theirs - v_rear**2 / 16.0 == pytest.approx(ours, rel=1e-12, abs=1e-9)
            compared += 1
    assert compared > 50
