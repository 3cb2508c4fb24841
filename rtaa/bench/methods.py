"""The methods a campaign compares, by name: (monitor, fallback, H) with a label.

The seven are the method's paper's six configurations plus the successor-safe
monitor with the MPC fallback:

| name | monitor | fallback | what it is |
| --- | --- | --- | --- |
| ``none`` | none | — | the faulty planner alone |
| ``current-state`` | current-state | conservative | S_p ∩ S_m at the current state only |
| ``platform-only`` | platform-only | conservative | S_p over H predicted successors |
| ``orca`` | orca | — (ORCA's own adjustment) | the ORCA trajectory-safety adapter |
| ``simplex`` | simplex | conservative | Simplex on the current S_p margins |
| ``rtaa`` | rtaa | conservative | successor-safe S_p ∩ S_m, the paper's fallback |
| ``rtaa-mpc`` | rtaa | mpc | successor-safe S_p ∩ S_m, the MPC fallback |

The baselines run the paper's conservative fallback as their safety controller
(Simplex's is a conservative one), never the MPC: only ``rtaa-mpc`` differs from
``rtaa`` in its fallback. A predicting monitor (``predicts``) uses the
campaign's traffic model, which every record and table carries; H is the
spec's unless a rollout overrides it. The command source (the planner) is an
axis of the campaign (`rtaa.bench.grid.Campaign.planners`), not of the method:
every method guards whichever planner the rollout runs.
"""

from __future__ import annotations

from dataclasses import dataclass

from rtaa.errors import UnknownName

__all__ = ["METHODS", "Method", "lookup_method"]


@dataclass(frozen=True)
class Method:
    """One configuration of the assurance loop, as a campaign runs it."""

    name: str
    """The registry name (``--methods``)."""
    label: str
    """How tables name it."""
    kind: str
    """The paper's type column: Diagnostic, Open-source, Adapted, Proposed."""
    monitor: str
    """A registered monitor."""
    fallback: str
    """A registered fallback (built even when the monitor never rejects)."""
    predicts: bool
    """The monitor predicts H successors with a traffic model."""


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("none", "No runtime assurance", "Diagnostic", "none", "conservative", False),
        Method("current-state", "Current-state mission monitor", "Diagnostic",
               "current-state", "conservative", False),
        Method("platform-only", "Platform-only future monitor", "Diagnostic",
               "platform-only", "conservative", True),
        Method("orca", "ORCA adapter", "Open-source", "orca", "conservative", False),
        Method("simplex", "Simplex platform RTA", "Adapted", "simplex", "conservative", False),
        Method("rtaa", "Successor-safe RTAA (conservative fallback)", "Proposed", "rtaa",
               "conservative", True),
        Method("rtaa-mpc", "Successor-safe RTAA (MPC fallback)", "Proposed", "rtaa", "mpc",
               True),
    )
}
"""Every method a campaign can run, by name, in table order."""


def lookup_method(name: str) -> Method:
    """The method registered as `name`; `UnknownName` naming the registered ones."""
    try:
        return METHODS[name]
    except KeyError:
        raise UnknownName("method", name, list(METHODS)) from None
