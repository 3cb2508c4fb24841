"""Fallback controllers: what runs when a monitor rejects the nominal command.

Importing this package registers the shipped fallbacks (``"conservative"``, ``"mpc"``).
"""

from rtaa.fallback.base import (
    FALLBACKS,
    Fallback,
    FallbackResult,
    input_is_finite,
    make_fallback,
    physical_state_is_finite,
    register_fallback,
)
from rtaa.fallback.conservative import ConservativeFallback, ConservativeSettings
from rtaa.fallback.emergency import EmergencyLaw, TimeGapSettings
from rtaa.fallback.mpc import MPCFallback, MPCSettings

__all__ = [  # noqa: RUF022 (grouped by role, as STYLE.md asks)
    # the interface and the registry
    "FALLBACKS",
    "Fallback",
    "FallbackResult",
    "make_fallback",
    "register_fallback",
    # fail-safe input checks
    "input_is_finite",
    "physical_state_is_finite",
    # the emergency law
    "EmergencyLaw",
    "TimeGapSettings",
    # shipped fallbacks
    "ConservativeFallback",
    "ConservativeSettings",
    "MPCFallback",
    "MPCSettings",
]
