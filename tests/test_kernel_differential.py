"""The successor-safe monitor decides exactly as the monitor of the reference commit did.

`tests/data/kernel_decisions.json.gz` holds what the monitor at the reference
commit (`REFERENCE`) decided in real guarded episodes: the three shipped
layouts, fault-free and under three fault schedules, 20 and 50 other vehicles,
two seeds, one at H = 4 and one at H = 2, 6 or 8, the rule planner with the MPC
fallback. The fallback's deadline is off, the loop's (`RunSettings.deadline`)
and, at the largest a mission may set (10 s), the MPC's own (the mission's
``fallback { deadline }``, which the MPC enforces by itself), so that an
episode does not depend on the machine's load. Each record is one
judgement: every `decide` the episode took ("decide"), every fallback plan the
assurance loop checked (`check_plan`, "mpc plan"), and at each decision state
four other commands ("other command": a lane either side, faster, slower) and a
plan that changes lane and speed within the period ("plan"). A record keeps the
verdict, the violated predicate, its region, its step k and its value (as an
exact hex float), with 16-bit digests of the judged input (of the states; the
other commands and plans are made from them) and of the predicted successors,
which keep the file under 300 KB.

The test runs the same episodes with today's monitor and compares every record
in order: the states are the same as long as the decisions are. The default
suite replays the first episodes; ``make test-slow`` replays them all.
``python tests/test_kernel_differential.py`` records the file again (only
meaningful at the reference commit: the file is the reference).
"""

from __future__ import annotations

import dataclasses
import gzip
import hashlib
import io
import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

from rtaa.model.command import Command, CommandPlan
from rtaa.model.state import MonitorInput
from rtaa.monitor.base import Decision
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.sim.runner import RunSettings, run_episode
from rtaa.sim.trace import encode_input
from rtaa.spec.compile import load_mission
from rtaa.spec.mission import MAX_FALLBACK_DEADLINE, Traffic

pytestmark = pytest.mark.sim  # replays guarded highway-env episodes

SPECS = Path(__file__).resolve().parents[1] / "specs"
FIXTURE = Path(__file__).resolve().parent / "data" / "kernel_decisions.json.gz"
REFERENCE = "a97b686"
"""The commit whose monitor recorded the fixture: rss with RSS's rear-vehicle rule (before
it, f79b2aa, the one-call kernel through CasADi's call, recorded the same verdicts of
every `decide`; 98 of the other commands and plans it accepted are now rejected)."""

LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
SCHEDULES = (None, "checkpoint_persistent", "restricted_partial", "infeasibility_persistent")
OTHER_HORIZONS = (2, 6, 8)
"""H of the second seed, by layout (the first runs at H = 4)."""
DEFAULT_SUITE_EPISODES = 1
"""Episodes the default suite replays (the rest are marked slow)."""


def episodes() -> list[dict[str, Any]]:
    """The recorded episodes' settings, in the fixture's order."""
    return [{"layout": layout, "schedule": schedule, "vehicles": vehicles, "horizon": horizon,
             "seed": seed}
            for vehicles in (20, 50) for n, layout in enumerate(LAYOUTS) for schedule in SCHEDULES
            for seed, horizon in ((0, 4), (1, OTHER_HORIZONS[n]))]


def _digest(data: Any) -> str:
    return hashlib.sha256(json.dumps(data).encode()).hexdigest()[:4]


_STATES = ("decide", "mpc plan")
"""The kinds of record whose input digest is kept: the others are made from a decide's."""


def _record(kind: str, inp: MonitorInput, judged: Command | CommandPlan,
            decision: Decision) -> list[Any]:
    if isinstance(judged, CommandPlan):
        key: Any = [encode_input(inp, judged.first),
                    [[c.target_lane, c.target_speed.hex()] for c in judged.commands],
                    judged.frames_per_command]
    else:
        key = encode_input(inp, judged)
    v = decision.violation
    successors = None if decision.successors is None else decision.successors.tobytes().hex()
    verdict = [decision.accepted, None, None, None, None] if v is None else [
        decision.accepted, v.predicate, v.region, v.step, float(v.margin).hex()]
    state = _digest(key) if kind in _STATES else None
    return [kind, state, *verdict, _digest(successors)]


def _other_commands(monitor: SuccessorSafeMonitor, inp: MonitorInput, u: Command
                    ) -> list[Command]:
    lanes = monitor.mission.road.lanes
    lane = min(max(inp.lane, 0), lanes - 1)
    return [Command(max(lane - 1, 0), u.target_speed), Command(min(lane + 1, lanes - 1),
            u.target_speed), Command(u.target_lane, u.target_speed + 5.0),
            Command(u.target_lane, max(u.target_speed - 8.0, 0.0))]


def _changing_plan(monitor: SuccessorSafeMonitor, inp: MonitorInput, u: Command
                   ) -> CommandPlan:
    """Towards the other side's lane for 5 frames, then back and slower, then faster."""
    lanes = monitor.mission.road.lanes
    lane = min(max(inp.lane, 0), lanes - 1)
    side = lane + 1 if lane + 1 < lanes else max(lane - 1, 0)
    speed = u.target_speed
    return CommandPlan((Command(side, speed), Command(lane, max(speed - 3.0, 0.0)),
                        Command(lane, speed + 2.0)), 5)


class Recorder:
    """Records every judgement of `SuccessorSafeMonitor` while installed."""

    def __init__(self, setattr_: Any) -> None:
        self.records: list[list[Any]] = []
        decide, check_plan = SuccessorSafeMonitor.decide, SuccessorSafeMonitor.check_plan
        records = self.records

        def recording_decide(monitor: SuccessorSafeMonitor, inp: MonitorInput, u: Command
                             ) -> Decision:
            decision = decide(monitor, inp, u)
            records.append(_record("decide", inp, u, decision))
            for other in _other_commands(monitor, inp, u):
                records.append(_record("other command", inp, other, decide(monitor, inp, other)))
            plan = _changing_plan(monitor, inp, u)
            records.append(_record("plan", inp, plan, check_plan(monitor, inp, plan)))
            return decision

        def recording_check_plan(monitor: SuccessorSafeMonitor, inp: MonitorInput,
                                 plan: CommandPlan) -> Decision:
            decision = check_plan(monitor, inp, plan)
            records.append(_record("mpc plan", inp, plan, decision))
            return decision

        setattr_(SuccessorSafeMonitor, "decide", recording_decide)
        setattr_(SuccessorSafeMonitor, "check_plan", recording_check_plan)


def run(episode: dict[str, Any], setattr_: Any) -> list[list[Any]]:
    """The records of one episode (`Recorder` installed with `setattr_`)."""
    base = load_mission(SPECS / f"{episode['layout']}.mission")
    mission = dataclasses.replace(
        base, traffic=Traffic(episode["vehicles"], base.traffic.density),
        fallback=dataclasses.replace(base.fallback, deadline=MAX_FALLBACK_DEADLINE),
    )
    settings = RunSettings(schedule=episode["schedule"], seed=episode["seed"], monitor="rtaa",
                           horizon=episode["horizon"], traffic="rss", fallback="mpc",
                           deadline=math.inf)
    recorder = Recorder(setattr_)
    run_episode(mission, settings)
    return recorder.records


def _fixture() -> list[dict[str, Any]]:
    with gzip.open(FIXTURE, "rt") as f:
        recorded: list[dict[str, Any]] = json.load(f)["episodes"]
    return recorded


def test_the_fixture_holds_over_2000_real_decision_states_and_every_kind_of_judgement():
    recorded = _fixture()
    assert [e["settings"] for e in recorded] == episodes()
    kinds = [r[0] for e in recorded for r in e["records"]]
    assert kinds.count("decide") >= 2000
    assert {"decide", "other command", "plan", "mpc plan"} <= set(kinds)
    verdicts = [r[2] for e in recorded for r in e["records"]]
    assert 0 < verdicts.count(False) < len(verdicts)
    regions = {r[4] for e in recorded for r in e["records"]}
    assert {"S_p", "S_m"} <= regions


@pytest.mark.parametrize("index", [
    pytest.param(i, marks=[] if i < DEFAULT_SUITE_EPISODES else [pytest.mark.slow])
    for i in range(len(episodes()))
])
def test_decisions_are_those_of_the_reference_kernel(index, monkeypatch):
    episode = _fixture()[index]
    records = run(episode["settings"], monkeypatch.setattr)
    expected = episode["records"]
    for n, (got, want) in enumerate(zip(records, expected, strict=False)):
        assert got[:2] == want[:2], f"record {n} ({want[0]}): a different state was judged"
        assert got == want, f"record {n} ({want[0]}): {got} != {want}"
    assert len(records) == len(expected)


def _record_fixture() -> None:
    """Write the fixture from the monitor of the running checkout."""
    saved: list[tuple[Any, str, Any]] = []

    def setattr_(owner: Any, name: str, value: Any) -> None:
        saved.append((owner, name, getattr(owner, name)))
        setattr(owner, name, value)

    recorded = []
    for episode in episodes():
        records = run(episode, setattr_)
        for owner, name, value in reversed(saved):
            setattr(owner, name, value)
        saved.clear()
        recorded.append({"settings": episode, "records": records})
        print(episode, len(records), file=sys.stderr)
    with gzip.GzipFile(FIXTURE, "wb", mtime=0) as raw, io.TextIOWrapper(raw) as f:
        json.dump({"reference": REFERENCE, "episodes": recorded}, f, separators=(",", ":"))


if __name__ == "__main__":
    _record_fixture()
