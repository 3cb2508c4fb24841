"""The emergency law: brake in lane to a safe gap. Written once; it never raises.

Every path that cannot run a verified plan ends here: a fallback whose solver
failed or overran its deadline, a plan the monitor's own S_p ∩ S_m check
rejected, a non-finite input (`rtaa.assurance`). It is also the paper's
conservative fallback (`rtaa.fallback.conservative`), which is this law with
status "ok".

Lane. The law targets the lane whose centre is nearest to the ego
(`rtaa.model.lane_index`, highway-env's own rule). A lane change that has
already crossed the lane boundary is therefore finished, one that has not is
abandoned — in both cases the ego ends in the lane it mostly occupies, and the
law never starts a lane change of its own.

Speed. Vehicles count as leaders when they are ahead (centre ahead of the
ego's) and their footprint overlaps the ego's corridor: the lateral band
covered by the ego's footprint and by the target lane. With headway h
(bumper to bumper), leader speed v_L, ego speed v₀, the law holds one target
speed v* for one decision period Δ (F frames of dt). highway-env's speed
tracking, v ← v + dt·(v* − v)/τ_acc at every frame, makes the speed error
shrink by r = 1 − dt/τ_acc per frame, so after the period

    v₁ = v* + ρ·(v₀ − v*),   distance driven = Δ·v* + a·(v₀ − v*),
    with ρ = r^F and a = τ_acc·(1 − ρ)

(exact on a straight lane at constant heading). Requiring the time-gap rule
h₁ ≥ g + τ·v₁ at the end of the period, with the leader at constant speed,
gives the largest admissible target speed

    v_gap = (h + v_L·Δ − g − (a + τ·ρ)·v₀) / (Δ − a + τ·(1 − ρ)),

minimised over all leaders, and the law commands

    v* = clip(min(v_gap, v₀), 0, speed_limit).

g = max(platform.gap, min_gap) and τ = max(platform.ttc, min_time_gap). The
min with v₀ makes it a speed *reduction*: the law never accelerates.
Whenever v_gap ≥ 0 the end-of-period gap is at least g + τ·v₁, so repeated
application keeps (or restores) headway ≥ g + τ·v, which also gives gap ≥ g
and TTC ≥ τ to a leader moving forward (h ≥ τ·v ≥ τ·(v − v_L)). When v_gap < 0
the gap cannot be restored within one period and v* = 0 brakes as hard as the
tracking law can. Vehicles behind are not considered: slowing down does not
help against them.

Fail-safe: with any non-finite physical input the law holds the reported lane
(clipped to the road, the lowest lane when even that is unusable) at target
speed 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rtaa.errors import ConfigError
from rtaa.fallback.base import physical_state_is_finite
from rtaa.model.command import Command
from rtaa.model.platform import lane_index
from rtaa.model.state import MonitorInput
from rtaa.model.vehicle import ModelConfig
from rtaa.spec.mission import Mission

__all__ = ["EmergencyLaw", "TimeGapSettings"]


@dataclass(frozen=True)
class TimeGapSettings:
    """Floors of the time-gap law, for missions whose S_p limits are loose or zero."""

    min_time_gap: float = 1.0
    """Smallest time gap τ the law keeps to a leader, s (used when platform.ttc is smaller)."""
    min_gap: float = 2.0
    """Smallest standstill gap g the law keeps, m (used when platform.gap is smaller)."""

    def __post_init__(self) -> None:
        if not self.min_time_gap > 0:
            raise ConfigError(f"min_time_gap must be positive, found {self.min_time_gap} s")
        if not self.min_gap >= 0:
            raise ConfigError(f"min_gap must be ≥ 0, found {self.min_gap} m")


class EmergencyLaw:
    """Keep the nearest lane and reduce speed until the time gap to the leader is restored."""

    def __init__(self, mission: Mission, settings: TimeGapSettings | None = None) -> None:
        self.mission = mission
        self.settings = settings or TimeGapSettings()
        config = ModelConfig.from_simulation(
            mission.simulation.frequency, mission.monitor.step, lane_width=mission.road.lane_width
        )
        self.time_gap = max(mission.platform.ttc, self.settings.min_time_gap)
        """τ of the time-gap rule, s."""
        self.standstill_gap = max(mission.platform.gap, self.settings.min_gap)
        """g of the time-gap rule, m."""
        self.period = config.step_duration
        """Δ: how long the command is held, s."""
        tau_acc = config.gains.tau_acc
        self._remaining = (1 - config.frame_dt / tau_acc) ** config.frames_per_step
        self._carried = tau_acc * (1 - self._remaining)

    def command(self, inp: object) -> Command:
        """The law's command at `inp`; never raises, whatever `inp` is."""
        try:
            return self.explain(inp)[0]  # type: ignore[arg-type]
        except Exception:  # fail-safe: a law that raises would leave nothing to run
            return Command(self._fallback_lane(inp), 0.0)

    def explain(self, inp: MonitorInput) -> tuple[Command, dict[str, float]]:
        """The command and the quantities behind it (the leader's headway and speed,
        v_gap, τ, g); a non-finite state gives the stop command and no quantities."""
        road = self.mission.road
        if not physical_state_is_finite(inp):
            return Command(self._fallback_lane(inp), 0.0), {}
        lane = int(lane_index(inp.y, road.lane_width, road.lanes))
        headway, leader_speed = self._leaders(inp, lane)
        gap_speeds = self._gap_speeds(headway, leader_speed, inp.speed)
        gap_speed = float(np.min(gap_speeds, initial=np.inf))
        target = min(max(min(gap_speed, inp.speed), 0.0), road.speed_limit)
        nearest = int(np.argmin(headway)) if headway.size else -1
        diagnostics = {
            "leader_headway": float(headway[nearest]) if headway.size else math.inf,
            "leader_speed": float(leader_speed[nearest]) if headway.size else math.nan,
            "gap_speed": gap_speed,
            "time_gap": self.time_gap,
            "standstill_gap": self.standstill_gap,
        }
        return Command(lane, target), diagnostics

    def _fallback_lane(self, inp: object) -> int:
        """The reported lane clipped to the road; 0 when there is no usable lane."""
        lanes = self.mission.road.lanes
        try:
            lane = float(inp.lane)  # type: ignore[attr-defined]
        except Exception:
            return 0
        return min(max(int(lane), 0), lanes - 1) if math.isfinite(lane) else 0

    def _leaders(self, inp: MonitorInput, lane: int) -> tuple[np.ndarray, np.ndarray]:
        """Headways (bumper to bumper, m) and longitudinal speeds of the vehicles ahead in
        the corridor between the ego's footprint and the target lane's band."""
        road, car = self.mission.road, self.mission.vehicle
        centre = road.lane_center(lane)
        low = min(inp.y - car.width / 2, centre - road.lane_width / 2)
        high = max(inp.y + car.width / 2, centre + road.lane_width / 2)
        others = inp.others
        ahead = others.x - inp.x
        counts = (others.y + car.width / 2 > low) & (others.y - car.width / 2 < high) & (ahead > 0)
        return ahead[counts] - car.length, others.vx[counts]

    def _gap_speeds(
        self, headway: np.ndarray, leader_speed: np.ndarray, speed: float
    ) -> np.ndarray:
        """v_gap per leader: the largest held target speed ending the period at the time gap."""
        tau, rho, carried, period = self.time_gap, self._remaining, self._carried, self.period
        slack = headway + leader_speed * period - self.standstill_gap
        slack = slack - (carried + tau * rho) * speed
        return slack / (period - carried + tau * (1 - rho))

