"""The lateral geometry of the static feasibility verdict (`rtaa.spec.geometry`)."""

from __future__ import annotations

import pytest

from rtaa.spec.compile import check_text
from rtaa.spec.geometry import least_travel


def _spec(lane: int, start: float, end: float, speed: float) -> str:
    return f"""mission m {{
    road {{ lanes 4; length 1000 m; speed_limit 30 m/s }}
    start {{ lane 0; position 0 m; speed {speed:g} m/s }}
    checkpoint A {{ lane {lane}; from {start:g} m to {end:g} m }}
    goal {{ from 900 m }}
    monitor {{ horizon 5; step 1 s }}
}}
"""


def _infeasible(text: str) -> bool:
    return any(d.code == "E-INFEASIBLE" for d in check_text(text).diagnostics)


def test_least_travel_is_full_braking_integrated() -> None:
    # Euler integration of full braking, fine steps: the closed form matches.
    for v0, b, tau in [(25.0, 7.0, 1.0), (25.0, 7.0, 5.0), (5.0, 7.0, 0.3), (0.0, 7.0, 2.0)]:
        v, x, dt = v0, 0.0, 1e-4
        for _ in range(round(tau / dt)):
            x += max(v, 0.0) * dt - (b * dt * dt / 2 if v > 0 else 0.0)
            v = max(v - b * dt, 0.0)
        assert least_travel(v0, b, tau) == pytest.approx(x, abs=1e-2)


def test_a_window_passed_before_the_lane_changes_can_finish_is_infeasible() -> None:
    # 3 lanes take ≥ 2.5 lane widths of lateral travel: ≥ 1.0 s; from 25 m/s at
    # full braking that is ≥ 21.5 m, past a window ending at 20 m.
    assert _infeasible(_spec(3, 10, 20, 25))


def test_the_geometry_decides_exactly_at_its_threshold() -> None:
    travel = least_travel(25.0, 7.0, 1.0)  # 21.5 m
    assert not _infeasible(_spec(3, 10, travel, 25))
    assert _infeasible(_spec(3, 10, travel - 0.01, 25))


def test_a_vehicle_that_can_stop_before_the_window_ends_is_not_flagged() -> None:
    # From 5 m/s it stops within 1.8 m; lanes can then change (the bound is loose).
    assert not _infeasible(_spec(3, 10, 20, 5))


def test_a_checkpoint_on_the_start_lane_needs_no_lateral_move() -> None:
    assert not _infeasible(_spec(0, 5, 6, 30))


@pytest.mark.parametrize("lanes", [1, 2, 3])
def test_more_lane_changes_close_the_window_sooner(lanes: int) -> None:
    flagged = [end for end in range(1, 40) if _infeasible(_spec(lanes, 0, end, 25))]
    assert flagged and max(flagged) < least_travel(25.0, 7.0, (lanes - 0.5) * 0.4) + 1
