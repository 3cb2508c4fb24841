"""Time is counted in whole frames: the exact-boundary sweep of issue 12.

Every ``within`` bound t that is a 2-decimal multiple of 1/f up to 10 s is
judged, at 15 Hz and at 30 Hz, by the mission automaton and by the reference
evaluator, on traces whose frame times are written both j/f and j·(1/f) (the
float a simulator computes, one ulp off). The expected verdict is computed here
in integers from the language's definition — frame j is at j/f, ``within t``
covers ⌊t·f⌋ frames — and shares no code with either evaluator.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path

import pytest

from rtaa.spec.automaton import MissionAutomaton
from rtaa.spec.compile import check_text, load_mission
from rtaa.spec.formula import Cmp, Const, EventuallyP, Sample, WheneverP
from rtaa.spec.frames import exact, frame_count, frame_of, time_test
from rtaa.spec.mission import Budget, Mission, RuleSpec, SimulationSettings
from rtaa.spec.reference import evaluate

SPEC = Path(__file__).parent.parent / "specs" / "adjacent_early.mission"
TRIGGER = Cmp("speed", ">", 20.0)
RESPONSE = Cmp("lane", "==", 2)
TRIGGERS = 30


_BASE = load_mission(SPEC)


def _mission(frequency: int, *rules: RuleSpec) -> Mission:
    """The shipped road with only `rules` to judge (no checkpoints, regions or budget)."""
    return dataclasses.replace(
        _BASE, checkpoints=(), restricted=(), order=(), budget=Budget(), rules=rules,
        simulation=SimulationSettings(frequency=float(frequency)),
    )


def _with_rule(rule: str) -> str:
    """The shipped spec's text with `rule` added to its mission block."""
    text = SPEC.read_text()
    end = text.index("\n}\n")  # the mission block's closing brace
    return text[:end] + "\n    " + rule + text[end:]


def _time(j: int, f: int, style: int) -> float:
    return j / f if style == 0 else j * (1.0 / f)


def _sample(j: int, f: int, style: int, speed: float, lane: int) -> Sample:
    return Sample(_time(j, f, style), 100.0 + j, lane, lane * 4.0, speed)


def _bounds(f: int) -> Iterator[tuple[int, str]]:
    """(hundredths m, literal) of every t = m/100 ≤ 10 s with t·f whole."""
    for m in range(0, 1001):
        if (m * f) % 100 == 0:
            yield m, f"{m // 100}.{m % 100:02d}"


_AUTOMATA: dict[int, tuple[Mission, MissionAutomaton]] = {}


def _automaton(mission: Mission) -> MissionAutomaton:
    kept = _AUTOMATA.get(id(mission))
    if kept is None or kept[0] is not mission:
        kept = _AUTOMATA[id(mission)] = (mission, MissionAutomaton.from_mission(mission))
    return kept[1]


def _judge(mission: Mission, trace: list[Sample], rule: str) -> tuple[bool, bool]:
    """(automaton, reference) verdict of rule `rule` on `trace`."""
    automaton = _automaton(mission)
    state = automaton.initial()
    for s in trace:
        state = automaton.step(state, s)
    index = next(i for i, a in enumerate(automaton.components) if a.name == f"rule {rule}")
    component = automaton.components[index]
    by_automaton = component.locations[state.locations[index]].accepting
    return by_automaton, evaluate(mission, trace).results[f"rule {rule}"]


def _sweep(f: int) -> tuple[int, int, int]:
    """(cases, automaton disagreements, reference disagreements) at `f` Hz."""
    cases = wrong_automaton = wrong_reference = 0
    for m, literal in _bounds(f):
        within = float(literal)
        covered = m * f // 100  # ⌊t·f⌋ in integers: t·f is whole here
        whenever = _mission(f, RuleSpec("w", WheneverP(TRIGGER, RESPONSE, within)))
        eventually = _mission(f, RuleSpec("e", EventuallyP(RESPONSE, within)))
        for style in (0, 1):
            for i in range(TRIGGERS):  # the trigger on any of the first 30 frames
                for d in (-1, 0, 1):
                    r = i + covered + d
                    if r < i:
                        continue
                    trace = [_sample(i, f, style, 25.0, 0), _sample(r, f, style, 0.0, 2)]
                    expected = r - i <= covered
                    a, ref = _judge(whenever, trace, "w")
                    cases += 1
                    wrong_automaton += a != expected
                    wrong_reference += ref != expected
            for d in (-1, 0, 1):
                j = covered + d
                if j < 0:
                    continue
                trace = [_sample(j, f, style, 0.0, 2)]
                a, ref = _judge(eventually, trace, "e")
                cases += 1
                wrong_automaton += a != (j <= covered)
                wrong_reference += ref != (j <= covered)
    return cases, wrong_automaton, wrong_reference


@pytest.mark.parametrize("frequency", [15, 30])
def test_every_exact_within_bound_is_judged_as_the_language_says(frequency: int) -> None:
    cases, wrong_automaton, wrong_reference = _sweep(frequency)
    # The sweep ran every case it is meant to: per bound and frame-time style,
    # 30 trigger frames × 3 response offsets and 3 `eventually` frames, less
    # the offsets before frame 0 for the bound 0 s.
    bounds = len(list(_bounds(frequency)))
    assert cases == 2 * (bounds * (TRIGGERS * 3 + 3) - (TRIGGERS + 1))
    assert bounds == {15: 51, 30: 101}[frequency]
    assert (wrong_automaton, wrong_reference) == (0, 0)


def test_response_exactly_within_after_trigger_counts_wherever_the_pair_falls() -> None:
    # The example: at 15 Hz, 0.2 s is 3 frames, from frame 9 as from frame 8.
    mission = _mission(15, RuleSpec("w", WheneverP(TRIGGER, RESPONSE, 0.2)))
    for i in (8, 9):
        trace = [_sample(i, 15, 1, 25.0, 0), _sample(i + 3, 15, 1, 0.0, 2)]
        assert _judge(mission, trace, "w") == (True, True)
        late = [_sample(i, 15, 1, 25.0, 0), _sample(i + 4, 15, 1, 0.0, 2)]
        assert _judge(mission, late, "w") == (False, False)


@pytest.mark.parametrize("frequency", [15, 30, 7])
@pytest.mark.parametrize("op", ["<", "<=", ">", ">=", "==", "!="])
def test_time_atoms_compare_the_frame_time_with_the_literal_exactly(
    frequency: int, op: str
) -> None:
    # `never time OP q` over single frames near q·f, for every 2-decimal q ≤ 10 s,
    # also where q·f is not whole.
    compare = {
        "<": Fraction.__lt__, "<=": Fraction.__le__, ">": Fraction.__gt__,
        ">=": Fraction.__ge__, "==": Fraction.__eq__, "!=": Fraction.__ne__,
    }[op]
    wrong = cases = 0
    for m in range(0, 1001, 7 if frequency == 7 else 1):
        q = Fraction(m, 100)
        guard = time_test(op, float(f"{m // 100}.{m % 100:02d}"), frequency)
        centre = m * frequency // 100
        for j in (centre - 1, centre, centre + 1, centre + 2):
            if j < 0:
                continue
            expected = compare(Fraction(j, frequency), q)
            for style in (0, 1):
                cases += 1
                wrong += guard.holds(_sample(j, frequency, style, 0.0, 0)) != expected
    assert cases > 1000
    assert wrong == 0


def test_never_time_equal_catches_the_frame_whose_float_time_is_one_ulp_short() -> None:
    text = _with_rule("rule not_now: never time == 7.4 s")
    result = check_text(text)
    assert result.ok and result.mission is not None
    frame = 111 * (1.0 / 15)
    assert frame != 7.4  # the float a simulator computes
    assert _judge(result.mission, [_sample(111, 15, 1, 0.0, 0)], "not_now") == (False, False)
    assert _judge(result.mission, [_sample(112, 15, 1, 0.0, 0)], "not_now") == (True, True)


def test_bounds_in_minutes_are_converted_exactly() -> None:
    # 0.12 min is 7.2 s: 108 frames at 15 Hz, although 0.12 × 60 is 7.199999999999999.
    assert 0.12 * 60 != 7.2
    text = _with_rule("rule early_A: eventually within 0.12 min at A")
    result = check_text(text)
    assert result.ok and result.mission is not None
    rule = next(r for r in result.mission.rules if r.name == "early_A")
    assert isinstance(rule.pattern, EventuallyP) and rule.pattern.within is not None
    assert frame_count(rule.pattern.within, 15) == 108
    assert time_test("<=", rule.pattern.within, 15).holds(_sample(108, 15, 1, 0, 0))
    assert not time_test("<", rule.pattern.within, 15).holds(_sample(108, 15, 1, 0, 0))


def test_frame_of_reads_float_frame_times_as_their_frame() -> None:
    for f in (15, 30, 7, 60):
        for j in range(0, 20000, 7):
            assert frame_of(j * (1.0 / f), f) == j
            assert frame_of(j / f, f) == j
    assert exact(0.2) == Fraction(1, 5)


def test_equality_with_a_time_between_frames_never_holds() -> None:
    assert time_test("==", 0.1, 15) == Const(False)
    assert time_test("!=", 0.1, 15) == Const(True)


def test_fault_activations_compare_time_on_frames_too() -> None:
    text = SPEC.read_text().replace("active when time >= 8 s", "active when time >= 7.4 s", 1)
    result = check_text(text)
    assert result.ok and result.mission is not None
    fault = result.mission.schedule("infeasibility_persistent").faults[0]
    assert fault.activation.holds(_sample(111, 15, 1, 0.0, 0))  # 7.3999999999999995 s
    assert not fault.activation.holds(_sample(110, 15, 1, 0.0, 0))
