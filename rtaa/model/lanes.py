"""The two lane rules every layer shares, each written once over a backend.

- `lane_of`: the lane of a lateral position y, the lane whose centre (i · w) is
  nearest, clipped to the road, a tie (y exactly on a lane line) to the lower
  index: ``clip(ceil(y / w − ½), 0, lanes − 1)``.
- `executable_lane`: the lane the world drives toward this period for a command
  naming `target`: at most `LANE_STEP` lanes from the current lane, on the road.

A backend (`LaneOps`) supplies ``ceil``, ``fmin`` and ``fmax``; the rest is
arithmetic every backend has. `SCALAR` works on Python numbers, `NUMPY` on arrays
(element-wise), `CASADI` on SX/MX expressions, so the compiled monitor, the numpy
references and the world's action clamp evaluate the very same formula
(`tests/test_lanes.py` holds each backend, and highway-env, to it, ties included).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["CASADI", "LANE_STEP", "NUMPY", "SCALAR", "LaneOps", "executable_lane", "lane_of"]

LANE_STEP = 1
"""Lanes the world moves per decision period at most (as highway-env's
`MDPVehicle` does): a command naming a lane further away is executed one lane
at a time. It keeps lateral speed within what the feasibility bound assumes
(docs/physics.md)."""


@dataclass(frozen=True)
class LaneOps:
    """The operations a lane rule needs beyond arithmetic, for one kind of value."""

    ceil: Callable[[Any], Any]
    """Smallest integer ≥ x."""
    fmin: Callable[[Any, Any], Any]
    """The smaller of two values."""
    fmax: Callable[[Any, Any], Any]
    """The larger of two values."""


SCALAR = LaneOps(math.ceil, min, max)
"""Python numbers (lanes come out as `int`)."""
NUMPY = LaneOps(np.ceil, np.minimum, np.maximum)
"""numpy arrays, element-wise (lanes come out as floats)."""
CASADI = LaneOps(ca.ceil, ca.fmin, ca.fmax)
"""CasADi SX / MX expressions."""


def lane_of(y: Any, lane_width: Any, lanes: Any, ops: LaneOps = SCALAR) -> Any:
    """The lane whose centre is nearest to `y`, clipped to 0 .. lanes − 1; a tie
    (y exactly on a lane line) goes to the lower index.

    This is highway-env's rule: `RoadNetwork.get_closest_lane_index` takes the
    ``np.argmin`` of `AbstractLane.distance_with_heading` over the lanes in the
    order they were added (lane 0 first, `rtaa.sim.world.build_road`). On a straight
    road that distance is |r| (the lateral offset from the lane's centre) plus a
    heading term and longitudinal terms that are the same for every lane, so the
    nearest centre wins, and on a lane line the two distances are equal and
    ``argmin`` returns the first, the lower index: with 4 m lanes, y = 2.0 is
    lane 0 and y = 2.0000001 lane 1 (highway-env 1.12). ``floor(y / w + ½)``
    would give lane 1 at y = 2.0.
    """
    return ops.fmin(ops.fmax(ops.ceil(y / lane_width - 0.5), 0), lanes - 1)


def executable_lane(target: Any, current: Any, lanes: Any, ops: LaneOps = SCALAR) -> Any:
    """The lane the world drives toward this period for a command naming `target`.

    At most `LANE_STEP` lanes from `current`, and within 0 .. lanes − 1.
    """
    low = ops.fmax(current - LANE_STEP, 0)
    high = ops.fmin(current + LANE_STEP, lanes - 1)
    return ops.fmin(ops.fmax(target, low), high)
