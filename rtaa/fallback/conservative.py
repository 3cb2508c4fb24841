"""The paper's fallback: conservative lane following and speed reduction.

"The fallback controller performs conservative lane-following and
speed-reduction maneuvers to preserve platform safety" (paper, Sec. III).
Made exact, that is the emergency law of `rtaa.fallback.emergency` — keep the
nearest lane, reduce speed until the time gap to the leader is restored —
registered as a fallback of its own, with status "ok", so the benchmark can
compare the paper's recovery with the MPC fallback's. The derivation of its
speed rule is in `rtaa.fallback.emergency`.

Fail-safe: with any non-finite physical input it returns the law's stop
command with status "emergency".
"""

from __future__ import annotations

import time

from rtaa.fallback.base import Fallback, FallbackResult, physical_state_is_finite, register_fallback
from rtaa.fallback.emergency import EmergencyLaw, TimeGapSettings
from rtaa.model.reachable import TrafficBounds
from rtaa.model.state import MonitorInput
from rtaa.spec.mission import Mission

__all__ = ["ConservativeFallback", "ConservativeSettings"]

ConservativeSettings = TimeGapSettings
"""The conservative fallback's settings are the time-gap law's floors."""


@register_fallback("conservative")
class ConservativeFallback(Fallback):
    """Keep the nearest lane and reduce speed until the time gap to the leader is restored.

    Options (keyword arguments of `make_fallback`) are the fields of
    `TimeGapSettings`; `traffic` is accepted and unused (the law sees the
    vehicles as they are now).
    """

    def __init__(
        self, mission: Mission, traffic: TrafficBounds | str | None = None, **options: float
    ) -> None:
        super().__init__(mission, traffic)
        self.law = EmergencyLaw(mission, TimeGapSettings(**options))
        """The time-gap law it runs."""
        self.settings = self.law.settings
        self.time_gap = self.law.time_gap
        """τ of the time-gap rule, s."""
        self.standstill_gap = self.law.standstill_gap
        """g of the time-gap rule, m."""
        self.period = self.law.period
        """Δ: how long the command is held, s."""

    def solve(self, inp: MonitorInput) -> FallbackResult:
        """Nearest lane, and the largest target speed ≤ v₀ that restores the time gap."""
        start = time.perf_counter()
        command, diagnostics = self.law.explain(inp)
        if not physical_state_is_finite(inp):
            return FallbackResult(
                command, status="emergency", cause="non-finite input",
                elapsed=time.perf_counter() - start,
            )  # fmt: skip
        return FallbackResult(command, diagnostics=diagnostics, elapsed=time.perf_counter() - start)
