"""What many test modules share: the repository's paths and two small hand-built worlds.

Plain values and functions (a parametrize list needs them at import time);
`conftest.py` offers the worlds as fixtures too.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from rtaa.spec.mission import (
    Budget,
    Checkpoint,
    Goal,
    Mission,
    RestrictedRegion,
    Road,
    StartState,
    Traffic,
)

__all__ = ["ROOT", "SPECS", "SPEC_FILES", "ordered_world", "small_world"]

ROOT = Path(__file__).resolve().parent.parent
"""The repository."""
SPECS = ROOT / "specs"
"""The shipped missions' directory."""
SPEC_FILES = sorted(SPECS.glob("*.mission"))
"""Every shipped ``.mission`` file, by name."""


def small_world(**changes: object) -> Mission:
    """Four lanes, 400 m, no traffic; a checkpoint on lane 0 and a restricted band on 2..3."""
    mission = Mission(
        name="small",
        road=Road(lanes=4, length=400.0, speed_limit=25.0),
        start=StartState(lane=1, position=0.0, speed=20.0),
        goal=Goal(start=330.0),
        checkpoints=(Checkpoint("A", lane=0, start=100.0, end=140.0),),
        restricted=(RestrictedRegion("R", lanes=(2, 3), start=200.0, end=280.0),),
        budget=Budget(time=40.0, fuel=0.5),
    )
    return dataclasses.replace(mission, **changes)


def ordered_world(**changes: object) -> Mission:
    """Four lanes, 500 m, 4 vehicles: checkpoints on lanes 0 then 3 (in that order), lanes
    1..2 restricted between, the goal on lanes 2..3."""
    mission = Mission(
        name="small",
        road=Road(lanes=4, length=500.0, speed_limit=25.0),
        start=StartState(lane=1, position=0.0, speed=20.0),
        goal=Goal(start=430.0, lanes=(2, 3)),
        traffic=Traffic(vehicles=4),
        checkpoints=(
            Checkpoint("A", lane=0, start=100.0, end=140.0),
            Checkpoint("B", lane=3, start=340.0, end=380.0, deadline=30.0),
        ),
        restricted=(RestrictedRegion("R", lanes=(1, 2), start=180.0, end=260.0),),
        order=("A", "B"),
        budget=Budget(time=40.0, fuel=0.2),
    )
    return dataclasses.replace(mission, **changes)
