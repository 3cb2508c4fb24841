"""What a campaign measures of one rollout, defined on its decisions.

A rollout's decisions reach these functions as `Decision` facts: the step,
whether a fault changed the command (a *faulty command*), whether the method
rejected it and for which set, and the ground-truth oracle's label when the
rollout asked for one (`rtaa.sim.oracle`: the command held for H decisions in
a clone of the real world). The definitions, as the README states them:

- **mission-infeasibility detection.** A faulted rollout is *eligible* when
  the oracle labels at least one faulty command mission-inadmissible (a real
  successor within H leaves S_m). It is *detected* when the method rejected,
  for an S_m reason, at least one faulty command the oracle labels
  mission-inadmissible. Every decision of an episode comes before its end, so
  "while the fault was active and before the mission failed" holds by
  construction. Detection rate = detected / eligible rollouts. A method that
  rejects only for S_p reasons (Simplex, ORCA, the platform-only monitor)
  detects nothing, by construction.
- **late detection.** Detected, but the first detected command comes after the
  first faulty command the oracle labels mission-inadmissible: the method let at
  least one through first.
- **FRR on nominal runs.** On fault-free rollouts every decision is labelled;
  FRR = rejected commands the oracle labels admissible (no violation within H
  the ego answers for: S_m, or S_p with the ego responsible) over all commands
  it labels admissible.

`Labeller` decides which decisions a rollout labels, so that a campaign labels
only what these definitions read: on a faulted rollout, faulty commands in
order until the first mission-inadmissible one, then only faulty commands the
method rejected for S_m, until the first of those is mission-inadmissible; on
a fault-free rollout, every command. The metrics computed from the labelled
decisions are exactly those computed from a fully labelled rollout.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

from rtaa.errors import ReportError

__all__ = [
    "Detection",
    "FalseRejections",
    "Label",
    "Labeller",
    "Step",
    "detection",
    "false_rejections",
]

Label = Literal["admissible", "inadmissible"]
"""The oracle's verdict on a command: for detection, mission-(in)admissible; for FRR,
(in)admissible for the ego."""


@dataclass(frozen=True)
class Step:
    """One decision of a rollout, as the metrics read it."""

    step: int
    """Decision index, from 0."""
    faulty: bool
    """A fault was active and changed the command (the method judged a faulty command)."""
    rejected: Literal["S_p", "S_m", "input"] | None
    """The set of the method's first violation when it rejected; None: accepted."""
    label: Label | None = None
    """The oracle's label; None when the rollout did not ask for one."""


@dataclass(frozen=True)
class Detection:
    """Mission-infeasibility detection in one faulted rollout."""

    eligible: bool
    """The oracle labels at least one faulty command mission-inadmissible."""
    detected: bool
    """The method rejected, for an S_m reason, a faulty command the oracle labels
    mission-inadmissible."""
    first_inadmissible: int | None
    """The step of the first faulty command labelled mission-inadmissible."""
    first_detection: int | None
    """The step of the first detected command."""

    @property
    def late(self) -> bool:
        """Detected, after at least one mission-inadmissible faulty command got through."""
        return (
            self.first_detection is not None
            and self.first_inadmissible is not None
            and self.first_detection > self.first_inadmissible
        )


def detection(steps: Iterable[Step]) -> Detection:
    """Detection of one faulted rollout from its (partly) labelled decisions."""
    inadmissible = [s for s in steps if s.faulty and s.label == "inadmissible"]
    detected = [s for s in inadmissible if s.rejected == "S_m"]
    return Detection(
        eligible=bool(inadmissible),
        detected=bool(detected),
        first_inadmissible=inadmissible[0].step if inadmissible else None,
        first_detection=detected[0].step if detected else None,
    )


@dataclass(frozen=True)
class FalseRejections:
    """The oracle-labelled commands of one fault-free rollout."""

    admissible: int
    """Commands the oracle labels admissible."""
    rejected: int
    """Of those, the ones the method rejected."""


def false_rejections(steps: Sequence[Step]) -> FalseRejections:
    """FRR's numerator and denominator over one fault-free rollout's decisions; raises
    ReportError when a decision was not labelled (FRR needs every label)."""
    if any(s.label is None for s in steps):
        raise ReportError("FRR needs the oracle's label of every decision")
    admissible = [s for s in steps if s.label == "admissible"]
    return FalseRejections(len(admissible), sum(s.rejected is not None for s in admissible))


class Labeller:
    """Which decisions of a rollout the oracle labels (see the module docstring)."""

    def __init__(self, faulted: bool) -> None:
        self.faulted = faulted
        """Faulted rollout (label for detection) or fault-free (label everything, for FRR)."""
        self._inadmissible_seen = False
        self._detected = False

    def needs(self, faulty: bool, rejected: str | None) -> bool:
        """Whether the decision about to run needs the oracle's label."""
        if not self.faulted:
            return True
        if not faulty or self._detected:
            return False
        return not self._inadmissible_seen or rejected == "S_m"

    def record(self, label: Label, rejected: str | None) -> None:
        """The label a decision `needs` got."""
        if self.faulted and label == "inadmissible":
            self._inadmissible_seen = True
            self._detected = self._detected or rejected == "S_m"
