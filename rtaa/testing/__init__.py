"""Hypothesis strategies for users' own property tests of rtaa missions."""

from rtaa.testing.missions import formulas, missions, patterns, samples, traces

__all__ = [
    # missions
    "formulas",
    "missions",
    "patterns",
    # what missions are judged on
    "samples",
    "traces",
]
