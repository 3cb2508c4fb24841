"""A compiled monitor's decision against its numpy twin's, shared by the property tests
of `decide` and `check_plan`."""

from __future__ import annotations

import numpy as np

from rtaa.monitor.base import Decision


def assert_judged_alike(compiled: Decision, reference: Decision, atol: float) -> None:
    """Same successors (within `atol`, m), same verdict, same first violation (its
    predicate, region and step) whenever both report one."""
    assert compiled.successors is not None and reference.successors is not None
    np.testing.assert_allclose(compiled.successors, reference.successors, atol=atol)
    assert compiled.accepted == reference.accepted
    if compiled.violation is not None and reference.violation is not None:
        a, b = compiled.violation, reference.violation
        assert (a.predicate, a.region, a.step) == (b.predicate, b.region, b.step)
