"""Hypothesis strategies for users' own property tests of rtaa missions."""

from rtaa.testing.malformed import MALFORMED_KINDS, malformed_decisions
from rtaa.testing.missions import formulas, missions, patterns, samples, traces
from rtaa.testing.monitor import command_plans, commands, monitor_inputs

__all__ = [  # noqa: RUF022 (grouped by role, as STYLE.md asks)
    # missions
    "formulas",
    "missions",
    "patterns",
    # what missions are judged on
    "samples",
    "traces",
    # what monitors are asked about
    "commands",
    "monitor_inputs",
    # what fallbacks plan
    "command_plans",
    # what monitors must reject without raising
    "MALFORMED_KINDS",
    "malformed_decisions",
]
