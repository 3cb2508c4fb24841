"""Platform-safety geometry S_p on a straight road: gap, time-to-collision, road margin.

Footprints are axis-aligned rectangles (length along x, width along y)
centred on each vehicle's position; the heading is ignored, as in the
mission language's definitions. Lane i's band is y ∈ [i·w − w/2, i·w + w/2]; the
road spans y ∈ [−w/2, (lanes − 1)·w + w/2].

Every function broadcasts: ego quantities may be scalars or arrays of any
shape S (e.g. the H successors of N candidates, S = (N, H)); the other vehicles'
arrays have shape (M,) or S + (M,), the last axis running over the vehicles.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from rtaa.model.lanes import NUMPY, lane_of

__all__ = ["gap", "lane_index", "road_margin", "ttc"]

Array = npt.NDArray[np.float64]


def lane_index(y: npt.ArrayLike, lane_width: float, lanes: int) -> npt.NDArray[np.int64]:
    """The lane whose centre is nearest to `y`, a tie to the lower index, as integers
    (`rtaa.model.lanes.lane_of` on arrays: highway-env's `get_closest_lane_index`)."""
    nearest = lane_of(np.asarray(y, dtype=float), lane_width, lanes, NUMPY)
    return np.asarray(nearest).astype(np.int64)


def _others(values: npt.ArrayLike) -> Array:
    return np.asarray(values, dtype=float)


def gap(
    ego_x: npt.ArrayLike,
    ego_y: npt.ArrayLike,
    others_x: npt.ArrayLike,
    others_y: npt.ArrayLike,
    length: float,
    width: float,
) -> Array:
    """Smallest Euclidean distance between the ego's footprint and any other's, m.

    All vehicles are `length` × `width`. 0 when footprints overlap; inf when
    there are no other vehicles.
    """
    ox, oy = _others(others_x), _others(others_y)
    if ox.shape[-1] == 0:
        return np.full(np.broadcast(np.asarray(ego_x), np.asarray(ego_y)).shape, np.inf)
    dx = np.maximum(np.abs(ox - np.asarray(ego_x, dtype=float)[..., None]) - length, 0.0)
    dy = np.maximum(np.abs(oy - np.asarray(ego_y, dtype=float)[..., None]) - width, 0.0)
    return np.min(np.hypot(dx, dy), axis=-1)


def ttc(
    ego_x: npt.ArrayLike,
    ego_speed: npt.ArrayLike,
    ego_lane: npt.ArrayLike,
    others_x: npt.ArrayLike,
    others_y: npt.ArrayLike,
    others_speed: npt.ArrayLike,
    length: float,
    width: float,
    lane_width: float,
    target_lane: npt.ArrayLike | None = None,
) -> Array:
    """Time-to-collision with the nearest vehicle ahead in the ego's lane band(s), s.

    A vehicle counts when its centre is ahead of the ego's (Δx > 0) and its
    footprint overlaps the band of `ego_lane` or, during a lane change, of
    `target_lane`. TTC = (Δx − length) / (v_ego − v_other) when closing on the
    nearest such vehicle (0 if the footprints already touch), inf when not
    closing or when no vehicle counts.
    """
    ox, oy, ov = _others(others_x), _others(others_y), _others(others_speed)
    ex = np.asarray(ego_x, dtype=float)[..., None]
    ev = np.asarray(ego_speed, dtype=float)[..., None]
    reach = lane_width / 2 + width / 2

    def in_band(lane: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        centre = np.asarray(lane, dtype=float)[..., None] * lane_width
        return np.abs(oy - centre) < reach

    counts = in_band(ego_lane)
    if target_lane is not None:
        counts = counts | in_band(target_lane)
    ahead = ox - ex
    headway, closing = np.broadcast_arrays(np.where(counts & (ahead > 0), ahead, np.inf), ev - ov)
    if headway.shape[-1] == 0:
        return np.full(headway.shape[:-1], np.inf)
    nearest = np.argmin(headway, axis=-1)[..., None]
    headway = np.take_along_axis(headway, nearest, axis=-1)[..., 0]
    closing = np.take_along_axis(closing, nearest, axis=-1)[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        time = np.maximum(headway - length, 0.0) / closing
    return np.where(np.isfinite(headway) & (closing > 0), time, np.inf)


def road_margin(ego_y: npt.ArrayLike, width: float, lane_width: float, lanes: int) -> Array:
    """Distance from the footprint's side to the nearer road edge, m; negative when off road."""
    y = np.asarray(ego_y, dtype=float)
    left = (y - width / 2) - (-lane_width / 2)
    right = ((lanes - 1) * lane_width + lane_width / 2) - (y + width / 2)
    return np.minimum(left, right)
