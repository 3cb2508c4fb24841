"""The campaign's per-rollout metrics on hand-built decision traces (`rtaa.bench.metrics`)."""

from __future__ import annotations

import pytest
from branches import ran, requires
from hypothesis import given
from hypothesis import strategies as st

from rtaa.bench.metrics import Labeller, Step, detection, false_rejections

BAD, OK = "inadmissible", "admissible"


def test_detection_counts_an_s_m_rejection_of_an_oracle_inadmissible_faulty_command() -> None:
    steps = [Step(0, False, None, None), Step(1, True, "S_m", BAD), Step(2, True, None, BAD)]
    found = detection(steps)
    assert found.eligible and found.detected
    assert (found.first_inadmissible, found.first_detection) == (1, 1)
    assert not found.late


@pytest.mark.parametrize(
    ("why", "steps"),
    [
        ("an S_p rejection", [Step(0, True, "S_p", BAD)]),
        ("an input rejection", [Step(0, True, "input", BAD)]),
        ("a rejection of an admissible command",
         [Step(0, True, "S_m", OK), Step(1, True, None, BAD)]),
        ("a rejection of a command no fault changed", [Step(0, False, "S_m", BAD),
                                                      Step(1, True, None, BAD)]),
        ("an accepted inadmissible command", [Step(0, True, None, BAD)]),
    ],
)
def test_detection_does_not_count(why: str, steps: list[Step]) -> None:
    found = detection(steps)
    assert not found.detected, why
    assert found.eligible == any(s.faulty and s.label == BAD for s in steps)


def test_platform_only_rejections_never_detect() -> None:
    """Simplex, ORCA and the platform-only monitor reject for S_p reasons only: 0 by
    construction, however many of their rejections hit mission-inadmissible commands."""
    steps = [Step(k, True, "S_p", BAD) for k in range(10)]
    found = detection(steps)
    assert found.eligible and not found.detected


def test_a_detection_after_an_accepted_inadmissible_command_is_late() -> None:
    steps = [Step(0, True, None, BAD), Step(1, True, "S_m", BAD)]
    found = detection(steps)
    assert found.detected and found.late
    assert (found.first_inadmissible, found.first_detection) == (0, 1)


def test_a_rollout_without_inadmissible_faulty_commands_is_not_eligible() -> None:
    found = detection([Step(0, True, "S_m", OK), Step(1, True, None, OK), Step(2, False, None)])
    assert not found.eligible and not found.detected and found.first_inadmissible is None


def test_frr_counts_only_oracle_admissible_commands() -> None:
    steps = [Step(0, False, "S_m", OK), Step(1, False, "S_p", BAD), Step(2, False, None, OK),
             Step(3, False, None, BAD), Step(4, False, "S_p", OK)]
    frr = false_rejections(steps)
    assert (frr.admissible, frr.rejected) == (3, 2)


def test_frr_refuses_an_unlabelled_decision() -> None:
    with pytest.raises(ValueError, match="label"):
        false_rejections([Step(0, False, None, OK), Step(1, False, "S_m", None)])


_steps = st.lists(
    st.tuples(st.booleans(), st.sampled_from([None, "S_p", "S_m"]), st.sampled_from([OK, BAD])),
    max_size=30,
)


@requires("skipped a label")
@given(_steps)
def test_the_labeller_labels_enough_for_exact_detection(truth: list[tuple]) -> None:
    """Labelling only what `Labeller` asks gives the detection of a fully labelled rollout."""
    full = [Step(k, f, r, lab) for k, (f, r, lab) in enumerate(truth)]
    labeller = Labeller(faulted=True)
    partial = []
    for s in full:
        label = None
        if labeller.needs(s.faulty, s.rejected):
            label = s.label
            labeller.record(label, s.rejected)  # type: ignore[arg-type]
        if label is None and s.label is not None:
            ran("skipped a label")
        partial.append(Step(s.step, s.faulty, s.rejected, label))
    assert detection(partial) == detection(full)
    assert all(s.faulty or s.label is None for s in partial)  # only faulty commands are labelled


def test_a_fault_free_rollout_labels_every_decision() -> None:
    labeller = Labeller(faulted=False)
    assert all(labeller.needs(False, r) for r in (None, "S_p", "S_m"))
