"""Responsibility-Sensitive Safety's safe longitudinal distance, written once.

Shalev-Shwartz, Shammah and Shashua (2017), Definition 1: a rear vehicle at
speed v_r behind a front vehicle at speed v_f, both driving the same direction,
keeps a safe distance when the bumper-to-bumper headway is at least

    d_min = [ v_r·ρ + ½·a·ρ² + (v_r + ρ·a)² / (2·b_min) − v_f² / (2·b_max) ]⁺

where, during the response time ρ, the rear vehicle accelerates by at most a
(``max_acceleration``) and then brakes by at least b_min (``min_braking``)
until it stops, while the front vehicle brakes by at most b_max
(``max_braking``). If the front vehicle brakes at b_max from now on and the
rear one responds so, neither collides — the rear is the one responsible.

`safe_longitudinal_distance` is written over a backend (numpy or CasADi): the
same function gives the monitor's compiled expression and the numpy value the
tests hold to Intel's ad-rss reference implementation (tests/test_rss.py).

rtaa's ego and highway-env. The world's tracking law brakes to a standstill
(target speed 0) as v ← v − dt·v/τ_acc per frame, so from speed v it stops
within exactly τ_acc·v (a geometric series: Σ dt·v·(1 − dt/τ_acc)ⁿ). RSS's
rear term with ρ = τ_acc, a = 0 and b_min = ∞ is that distance exactly
(`ego_response`), and b_max = 6 m/s² is highway-env's IDM braking clip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from rtaa.errors import ConfigError

__all__ = ["RssParams", "ego_response", "rss_distance", "safe_longitudinal_distance"]


@dataclass(frozen=True)
class RssParams:
    """The dynamics RSS assumes of a rear and a front vehicle (Definition 1)."""

    response_time: float
    """ρ: how long the rear vehicle takes to start braking, s; ≥ 0."""
    max_acceleration: float
    """a: the rear vehicle's largest acceleration during ρ, m/s²; ≥ 0."""
    min_braking: float
    """b_min: the rear vehicle's least braking after ρ, m/s²; > 0 (may be inf)."""
    max_braking: float
    """b_max: the front vehicle's hardest braking, m/s²; > 0."""

    def __post_init__(self) -> None:
        for name in ("response_time", "max_acceleration"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ConfigError(f"RSS {name} must be finite and ≥ 0, found {value}")
        if not self.min_braking > 0:
            raise ConfigError(f"RSS min_braking must be > 0, found {self.min_braking}")
        if not (self.max_braking > 0 and math.isfinite(self.max_braking)):
            raise ConfigError(f"RSS max_braking must be finite and > 0, found {self.max_braking}")


def ego_response(tau_acc: float, front_braking: float) -> RssParams:
    """RSS parameters of rtaa's ego behind traffic braking by at most `front_braking`:
    ρ = τ_acc, a = 0, b_min = ∞, so the rear term is the tracking law's exact
    stopping distance τ_acc·v (see the module docstring)."""
    return RssParams(tau_acc, 0.0, math.inf, front_braking)


def rss_distance(
    v_rear: Any, v_front: Any, response_time: Any, max_acceleration: Any, min_braking: Any,
    max_braking: Any, backend: ModuleType = np,
) -> Any:
    """d_min of RSS Definition 1 (m, ≥ 0) on `backend` (numpy arrays, which broadcast,
    or casadi expressions); the parameters may be numbers or expressions too (a
    `min_braking` of inf drops the rear's braking term)."""
    speed = v_rear + response_time * max_acceleration
    rear = (v_rear * response_time + 0.5 * max_acceleration * response_time**2
            + speed**2 / (2 * min_braking))
    return backend.fmax(rear - v_front**2 / (2 * max_braking), 0.0)


def safe_longitudinal_distance(
    v_rear: Any, v_front: Any, params: RssParams, backend: ModuleType = np
) -> Any:
    """d_min of RSS Definition 1 (m, ≥ 0) for rear and front speeds (m/s, ≥ 0)."""
    p = params
    return rss_distance(v_rear, v_front, p.response_time, p.max_acceleration, p.min_braking,
                        p.max_braking, backend)
