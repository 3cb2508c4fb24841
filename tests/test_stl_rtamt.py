"""The STL export held against RTAMT: rtaa's verdict equals RTAMT's, pattern by pattern.

Needs the optional extra (`pip install 'rtaa[interop]'`, or `make test-interop`)
and is skipped without it. For each of the six rule patterns, random formulas
over every kind of atom are judged on ≥ 1,000 random finite traces by rtaa's
reference evaluator (`rtaa.spec.reference`) and by RTAMT's offline discrete-time
monitor on the exported text (`rtaa export --to stl`); the verdicts must agree,
and RTAMT's robustness at time 0 must never be 0 (the export writes every atom
so that the sign decides). Real-valued signals take values off the thresholds
(multiples of 1/2 against odd multiples of 1/4, exact in binary): at a threshold
STL's robustness is 0 and cannot tell ``<`` from ``<=``, which the export
documents. `within` bounds are drawn on and off whole frames, and a share of the
traces puts the deciding sample exactly at frame N = ⌊t·f⌋ after the trigger,
or at N + 1.

RTAMT 0.4.10 crashes on a one-sample dataset (``UnboundLocalError: duration``,
in the sampling-period check after the robustness is computed). A one-sample
trace is therefore evaluated as two copies of its sample: every exported rule is
a min/max over state formulas of samples that are then all equal, so its
robustness at time 0 is the same.
"""

from __future__ import annotations

import logging
import math
import random
from collections import Counter
from typing import Any

import pytest
from shared import SPECS

from rtaa.spec import formula as f
from rtaa.spec.compile import load_mission
from rtaa.spec.frames import frame_count
from rtaa.spec.mission import Goal, Mission, Road, RuleSpec, SimulationSettings, StartState
from rtaa.spec.reference import evaluate
from rtaa.spec.stl import StlExport, to_stl

rtamt = pytest.importorskip("rtamt", reason="RTAMT is not installed: pip install 'rtaa[interop]'")
pytestmark = pytest.mark.interop

PATTERNS = ("always", "never", "eventually", "eventually within", "before", "whenever")
FORMULAS, TRACES = 40, 30  # per pattern: 40 formulas × 30 traces = 1,200 traces
FREQUENCIES = (15.0, 10.0, 4.0, 7.5)
ROAD = Road(lanes=4, length=400.0, speed_limit=30.0)
AT_A = f.AtRegion("A", 0, 0, 100.0, 160.0)
AT_B = f.AtRegion("B", 1, 1, 150.0, 220.0)
AT_GOAL = f.AtRegion("goal", 1, 2, 250.0, math.inf)
IN_R = f.Overlaps("R", 6.0, 14.0, 120.0, 200.0, 1.0)
IN_A = f.Overlaps("A", -2.0, 2.0, 100.0, 160.0, 1.0)
OPS = ("<", "<=", ">", ">=", "==", "!=")


STEPS = {15.0: 0.2, 10.0: 0.1, 4.0: 0.25, 7.5: 0.4}
"""Per frequency, a decimal duration that is a whole number of frames."""


def _seconds(rng: random.Random, frequency: float) -> float:
    """A time bound: half on whole frames (an exact boundary), half midway between."""
    step = STEPS[frequency]
    t = step * rng.randrange(0, 8) + (0.0 if rng.random() < 0.5 else step / 2)
    return round(t, 10)  # the shortest decimal: 0.6, not 0.6000000000000001


def _atom(rng: random.Random, frequency: float) -> f.StateFormula:
    kind = rng.randrange(9)
    if kind < 5:
        return (AT_A, AT_B, AT_GOAL, IN_R, IN_A)[kind]
    if kind == 5:
        return f.Cmp("lane", rng.choice(OPS), float(rng.randrange(4)))
    if kind == 6:
        return f.Cmp("time", rng.choice(OPS), _seconds(rng, frequency))
    var = rng.choice(("speed", "gap", "ttc", "position", "fuel"))
    scale = {"speed": 25.0, "gap": 4.0, "ttc": 2.0, "position": 180.0, "fuel": 1.5}[var]
    threshold = scale + (2 * rng.randrange(-6, 6) + 1) / 4  # odd quarters: never a value
    return f.Cmp(var, rng.choice(("<", "<=", ">", ">=")), threshold)


def _formula(rng: random.Random, frequency: float, depth: int = 2) -> f.StateFormula:
    roll = rng.random()
    if depth == 0 or roll < 0.45:
        return _atom(rng, frequency) if rng.random() > 0.03 else f.Const(rng.random() < 0.5)
    if roll < 0.6:
        return f.Neg(_formula(rng, frequency, depth - 1))
    parts = tuple(_formula(rng, frequency, depth - 1) for _ in range(rng.randrange(2, 4)))
    return f.Conj(parts) if roll < 0.8 else f.Disj(parts)


def _pattern(kind: str, rng: random.Random, frequency: float) -> f.PatternSpec:
    p, q = _formula(rng, frequency), _formula(rng, frequency)
    if kind == "always":
        return f.AlwaysP(p)
    if kind == "never":
        return f.AlwaysP(f.Neg(p))
    if kind == "eventually":
        return f.EventuallyP(p)
    if kind == "eventually within":
        return f.EventuallyP(p, _seconds(rng, frequency))
    if kind == "before":
        return f.BeforeP(p, q)
    return f.WheneverP(p, q, _seconds(rng, frequency))


def _sample(
    rng: random.Random, frame: int, frequency: float, previous: f.Sample | None
) -> f.Sample:
    """A sample that mostly keeps the previous values (so patterns are decided both ways)."""
    if previous is not None and rng.random() < 0.6:
        values = previous
    else:
        lane = rng.randrange(4)
        values = f.Sample(
            time=0.0, position=rng.randrange(8, 29) * 10.0, lane=lane,
            y=lane * 4.0 + rng.choice((-1.5, 0.0, 1.5)), speed=rng.randrange(44, 58) / 2,
            gap=rng.choice((math.inf, rng.randrange(0, 16) / 2)),
            ttc=rng.choice((math.inf, rng.randrange(0, 8) / 2)), fuel=rng.randrange(0, 8) / 2,
        )  # fmt: skip
    return f.Sample(frame * (1 / frequency), values.position, values.lane, values.y,
                    values.speed, values.gap, values.ttc, values.fuel)  # fmt: skip


def _trace(rng: random.Random, frequency: float) -> list[f.Sample]:
    n = 1 if rng.random() < 0.05 else rng.randrange(2, 31)
    out: list[f.Sample] = []
    for j in range(n):
        out.append(_sample(rng, j, frequency, out[-1] if out else None))
    return out


def _place(trace: list[f.Sample], frame: int, region: f.AtRegion, frequency: float) -> None:
    """Put the vehicle in `region` (and nowhere near A or B) at `frame` only."""
    for j, s in enumerate(trace):
        lane, position = (region.lane_low, region.start + 5.0) if j == frame else (3, 300.0)
        trace[j] = f.Sample(j * (1 / frequency), position, lane, lane * 4.0, s.speed)


def _boundary_case(kind: str, rng: random.Random) -> tuple[Mission, list[f.Sample]]:
    """A trace whose deciding sample is exactly N frames after its trigger, or N + 1."""
    frequency = rng.choice(FREQUENCIES)
    within = _seconds(rng, frequency)
    n = frame_count(within, frequency)
    trigger = rng.randrange(0, 4) if kind == "whenever" else 0
    offset = n + rng.randrange(2)
    trace = _trace(random.Random(rng.random()), frequency)
    # Long enough for the trigger; the deciding frame is sometimes the last one, sometimes
    # just past the end (the window is cut off).
    length = max(trigger + 1, trigger + offset + rng.randrange(3))
    trace += [trace[-1]] * max(0, length - len(trace))
    _place(trace, trigger + offset, AT_A, frequency)
    if kind == "whenever":
        trace[trigger] = f.Sample(trigger / frequency, AT_B.start + 5.0, 1, 4.0, 20.0)
        pattern: f.PatternSpec = f.WheneverP(AT_B, AT_A, within)
    else:
        pattern = f.EventuallyP(AT_A, within)
    return _mission(pattern, frequency), trace


def _mission(pattern: f.PatternSpec, frequency: float) -> Mission:
    return Mission("m", ROAD, StartState(1, 0.0, 20.0), Goal(start=250.0, lanes=(1, 2)),
                   simulation=SimulationSettings(frequency),
                   rules=(RuleSpec("r", pattern),))  # fmt: skip


class _Rtamt:
    """One parsed RTAMT specification of an export, evaluated on many traces."""

    def __init__(self, export: StlExport) -> None:
        self.export = export
        self.spec = rtamt.StlDiscreteTimeSpecification()
        self.spec.spec = export.text()
        self.spec.parse()

    def robustness(self, trace: list[f.Sample]) -> float:
        data = self.export.dataset(trace)
        if len(trace) == 1:  # RTAMT 0.4.10's UnboundLocalError: two copies of the sample
            data = {k: v * 2 for k, v in data.items()}
            data["time"] = [0.0, 1.0]
        return float(self.spec.evaluate(data)[0][1])


def _judge(mission: Mission, traces: list[list[f.Sample]], counts: Counter[str]) -> None:
    export = to_stl(mission)
    (rule,) = export.rules
    assert rule.formula is not None, rule.reason
    monitor = _Rtamt(export)
    for trace in traces:
        ours = evaluate(mission, trace).results["rule r"]
        rho = monitor.robustness(trace)
        assert rho != 0, f"robustness 0 on {rule.formula}"
        assert ours == (rho > 0), f"{rule.formula}: rtaa {ours}, RTAMT ρ = {rho} on {trace}"
        counts["traces"] += 1
        counts["holds" if ours else "violated"] += 1
        counts["one sample"] += len(trace) == 1


@pytest.fixture(autouse=True)
def _quiet_rtamt() -> Any:
    logging.getLogger().setLevel(logging.ERROR)  # RTAMT warns about implicit declarations
    yield


@pytest.mark.parametrize("kind", PATTERNS)
def test_verdicts_equal_rtamt_on_random_traces(kind: str, capsys: Any) -> None:
    rng = random.Random(f"stl-{kind}")
    counts: Counter[str] = Counter()
    for _ in range(FORMULAS):
        frequency = rng.choice(FREQUENCIES)
        mission = _mission(_pattern(kind, rng, frequency), frequency)
        _judge(mission, [_trace(rng, frequency) for _ in range(TRACES)], counts)
    if kind in ("eventually within", "whenever"):
        for _ in range(200):
            mission, trace = _boundary_case(kind, rng)
            _judge(mission, [trace], counts)
            counts["boundary"] += 1
    with capsys.disabled():
        print(f"\n{kind}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    assert counts["traces"] >= 1_000
    assert counts["holds"] >= 100 and counts["violated"] >= 100, counts
    assert counts["one sample"] >= 20, counts


def test_exported_tour_parses_in_rtamt() -> None:
    export = to_stl(load_mission(SPECS / "tour.mission"))
    assert len(export.exported) == 6
    _Rtamt(export)  # raises on a syntax error


@pytest.mark.parametrize("frames", [1, 2, 5])
def test_one_sample_dataset_still_crashes_rtamt(frames: int) -> None:
    """The workaround is needed while RTAMT's evaluate fails on one sample."""
    spec = rtamt.StlDiscreteTimeSpecification()
    spec.spec = "input float a\noutput float out\nout = always(a > 0)"
    spec.parse()
    data = {"time": [float(t) for t in range(frames)], "a": [1.0] * frames}
    if frames == 1:
        with pytest.raises(UnboundLocalError):
            spec.evaluate(data)
    else:
        assert spec.evaluate(data)[0][1] == 1.0
