"""`Command`: what a planner emits, a fault corrupts and a monitor judges; `CommandPlan`:
what a fallback plans (a command per fallback step) and the world executes as planned."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rtaa.errors import ConfigError
from rtaa.model.lanes import LANE_STEP, executable_lane

__all__ = ["LANE_STEP", "Command", "CommandPlan", "executable_lane"]

__all__ = ["LANE_STEP", "Command", "CommandPlan", "executable_lane"]


@dataclass(frozen=True, slots=True)
class Command:
    """A high-level driving command, held over one decision period.

    The ego's tracking law (highway-env's lane and speed controllers, mirrored
    in `rtaa.model`) turns it into steering and acceleration at every frame.
    """

    target_lane: int
    """Lane index to drive in (0 = leftmost)."""
    target_speed: float
    """Speed to track, m/s."""

    def is_finite(self) -> bool:
        """True when the target speed is a finite number (fail-safe checks use it)."""
        return math.isfinite(self.target_speed)


@dataclass(frozen=True, slots=True)
class CommandPlan:
    """A sequence of commands, each held for `frames_per_command` simulation frames.

    What an optimal-control fallback plans and the world executes: the world sets
    command j as the ego's target at frame j · `frames_per_command` of the period
    (the same tracking law then turns it into controls at every frame), and a
    predicting monitor checks the same per-frame commands. Past its last command a
    plan holds that command (`per_frame`).
    """

    commands: tuple[Command, ...]
    """The planned commands, in order (at least one)."""
    frames_per_command: int
    """Frames each command is held (the fallback's step δ × the simulation frequency)."""

    def __post_init__(self) -> None:
        if not self.commands:
            raise ConfigError("a command plan needs at least one command")
        if self.frames_per_command < 1:
            raise ConfigError(
                f"a plan holds each command for ≥ 1 frame, found {self.frames_per_command}"
            )

    @property
    def first(self) -> Command:
        """The command the plan starts with (what a command-only world would hold)."""
        return self.commands[0]

    def command_at(self, frame: int) -> Command:
        """The command held at `frame` (0 = the first frame of the plan)."""
        index = min(frame // self.frames_per_command, len(self.commands) - 1)
        return self.commands[index]

    def per_frame(self, frames: int) -> np.ndarray:
        """(frames, 2) rows (target_lane, target_speed) for frames 0 .. frames − 1."""
        rows = np.array([(c.target_lane, c.target_speed) for c in self.commands], dtype=float)
        index = np.minimum(np.arange(frames) // self.frames_per_command, len(rows) - 1)
        return rows[index]

    @classmethod
    def held(cls, command: Command) -> CommandPlan:
        """The plan that holds one command (what the world does with a bare `Command`)."""
        return cls((command,), 1)
