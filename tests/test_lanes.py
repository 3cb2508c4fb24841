"""The lane rules' one definition (`rtaa.model.lanes`) against highway-env, and every
backend's twin against the definition, ties (y exactly on a lane line) included."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from branches import ran, requires
from hypothesis import given
from hypothesis import strategies as st

from rtaa.model.lanes import CASADI, NUMPY, SCALAR, executable_lane, lane_of
from rtaa.model.platform import lane_index
from rtaa.monitor import kernel
from rtaa.sim.world import build_road

# Widths whose lane lines (i + ½)·w are exact binary numbers, so a tie is a tie for
# highway-env's |y − i·w| too.
WIDTHS = (4.0, 3.5, 3.0, 2.5, 3.75)
LANES = (1, 2, 3, 4, 5)

_ROADS: dict[tuple[float, int], object] = {}


def _highway_lane(y: float, width: float, lanes: int, heading: float) -> int:
    """highway-env's own lane index of the position (100, y) on a road like the world's."""
    road = _ROADS.get((width, lanes))
    if road is None:
        config = {"lanes_count": lanes, "lane_width": width, "road_length": 1000.0,
                  "speed_limit": 30.0}
        road = _ROADS[(width, lanes)] = build_road(config, np.random.RandomState(0))
    return int(road.network.get_closest_lane_index(np.array([100.0, y]), heading)[2])  # type: ignore[attr-defined]


def _symbolic(width: float, lanes: int) -> tuple[ca.Function, ca.Function]:
    y = ca.SX.sym("y")
    ym = ca.MX.sym("y")
    return (ca.Function("lane_sx", [y], [lane_of(y, width, lanes, CASADI)]),
            ca.Function("lane_mx", [ym], [kernel.lane_of(ym, width, lanes)]))


@st.composite
def positions(draw: st.DrawFn) -> tuple[float, float, int]:
    """(y, width, lanes): y exactly on a lane line (ties), or anywhere on and off the road."""
    width, lanes = draw(st.sampled_from(WIDTHS)), draw(st.sampled_from(LANES))
    if draw(st.booleans()):
        line = draw(st.integers(-2, lanes + 1))
        return (line + 0.5) * width, width, lanes
    return draw(st.floats(-3 * width, (lanes + 2) * width)), width, lanes


@requires("tie", "between lines", "off the road")
@given(positions(), st.floats(-0.5, 0.5))
def test_lane_of_is_highway_envs_closest_lane_ties_to_the_lower_index(case, heading):
    y, width, lanes = case
    offset = y / width - 0.5
    if offset == round(offset):
        ran("tie")
    elif abs(offset - round(offset)) < 1e-9:
        return  # within rounding of a non-tie lane line: y / w and |y − i·w| round apart
    else:
        ran("between lines")
    if not -width / 2 <= y <= (lanes - 0.5) * width:
        ran("off the road")
    assert lane_of(y, width, lanes) == _highway_lane(y, width, lanes, heading)


@requires("tie")
@given(positions())
def test_every_backend_computes_the_one_lane_of_rule(case):
    y, width, lanes = case
    if (y / width - 0.5) == round(y / width - 0.5):
        ran("tie")
    expected = lane_of(y, width, lanes, SCALAR)
    sx, mx = _symbolic(width, lanes)
    assert float(lane_of(np.array([y]), width, lanes, NUMPY)[0]) == expected
    assert int(lane_index(y, width, lanes)) == expected
    assert float(sx(y)) == expected
    assert float(mx(y)) == expected


@requires("clamped", "as commanded")
@given(st.integers(-3, 8), st.integers(0, 5), st.integers(1, 6))
def test_every_backend_computes_the_one_executable_lane_rule(target, current, lanes):
    current = min(current, lanes - 1)
    expected = executable_lane(target, current, lanes)
    ran("as commanded" if expected == target else "clamped")
    t, c = ca.SX.sym("t"), ca.SX.sym("c")
    sx = ca.Function("executable", [t, c], [executable_lane(t, c, lanes, CASADI)])
    assert float(sx(target, current)) == expected
    arrays = executable_lane(np.array([target]), np.array([current]), lanes, NUMPY)
    assert float(arrays[0]) == expected
    assert abs(expected - current) <= 1 and 0 <= expected <= lanes - 1


@pytest.mark.parametrize("width", WIDTHS)
def test_a_lane_line_belongs_to_the_lower_lane(width):
    for line in range(3):
        assert lane_of((line + 0.5) * width, width, 4) == line
        assert _highway_lane((line + 0.5) * width, width, 4, 0.0) == line
