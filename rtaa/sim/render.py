"""The mission drawn over highway-env's view: checkpoints, restricted zones, goal, command.

`MissionViewer` is highway-env's `EnvViewer` with the mission layer inserted
between the road and the traffic, and a head-up line of text on top. It
always draws offscreen for ``rgb_array`` (highway-env skips drawing entirely
under ``SDL_VIDEODRIVER=dummy``, which would make headless frames blank).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pygame
from highway_env.envs.common.graphics import EnvViewer
from highway_env.road.graphics import RoadGraphics, WorldSurface

if TYPE_CHECKING:
    from rtaa.sim.env import MissionEnv
    from rtaa.sim.state import WorldState

__all__ = ["MissionViewer"]

CHECKPOINT_COLOR = (30, 144, 255)
"""Checkpoint stretch (translucent over the lane)."""
VISITED_COLOR = (140, 140, 255)
"""A checkpoint already visited."""
RESTRICTED_COLOR = (220, 30, 30)
"""Restricted zone fill and hatching."""
GOAL_COLOR = (40, 200, 40)
COMMAND_COLOR = (230, 0, 230)
"""The target-lane marker and the command text."""
TEXT_COLOR = (255, 255, 255)

_FILL_ALPHA = 110
_HATCH_SPACING = 12  # px
_MARKER_AHEAD = 12.0  # m ahead of the ego where the target-lane marker sits


class MissionViewer(EnvViewer):
    """highway-env's viewer plus the mission overlays of `MissionEnv`."""

    env: MissionEnv

    def __init__(self, env: MissionEnv) -> None:
        super().__init__(env)
        self.enabled = True
        self._font = pygame.font.Font(None, 18)

    def window_position(self) -> np.ndarray:
        """Follow the ego along the road, but keep the road's width centred."""
        mission = self.env.mission
        middle = (mission.road.lanes - 1) * mission.road.lane_width / 2
        return np.array([float(self.env.vehicle.position[0]), middle])

    def pixel_of(self, x: float, y: float) -> tuple[int, int]:
        """(column, row) in the last rendered image of the world point (x, y)."""
        return self.sim_surface.pos2pix(x, y)

    def display(self) -> None:
        """Draw road, mission layer, traffic and the head-up text, from the env's one
        snapshot of the instant (`MissionEnv.decision_state`)."""
        state = self.env.decision_state()
        surface = self.sim_surface
        surface.move_display_window_to(self.window_position())
        RoadGraphics.display(self.env.road, surface)
        self._draw_mission(surface, state)
        RoadGraphics.display_traffic(
            self.env.road,
            surface,
            simulation_frequency=self.env.config["simulation_frequency"],
            offscreen=self.offscreen,
        )
        self._draw_command(surface)
        self._draw_hud(surface, state)
        if not self.offscreen:
            self.screen.blit(surface, (0, 0))
            pygame.display.flip()

    # --- layers --------------------------------------------------------------

    def _band(
        self, surface: WorldSurface, x0: float, x1: float, lane_low: int, lane_high: int
    ) -> pygame.Rect:
        width = self.env.mission.road.lane_width
        left, top = surface.pos2pix(x0, lane_low * width - width / 2)
        right, bottom = surface.pos2pix(x1, lane_high * width + width / 2)
        return pygame.Rect(left, top, max(right - left, 1), max(bottom - top, 1))

    def _fill(self, surface: WorldSurface, rect: pygame.Rect, color: tuple[int, int, int]) -> None:
        layer = pygame.Surface(rect.size, pygame.SRCALPHA)
        layer.fill((*color, _FILL_ALPHA))
        surface.blit(layer, rect.topleft)

    def _label(self, surface: WorldSurface, text: str, at: tuple[int, int],
               color: tuple[int, int, int]) -> None:
        surface.blit(self._font.render(text, True, color), at)

    def _draw_mission(self, surface: WorldSurface, state: WorldState) -> None:
        mission = self.env.mission
        visited = state.visited
        for region in mission.restricted:
            rect = self._band(surface, region.start, region.end, *region.lanes)
            self._fill(surface, rect, RESTRICTED_COLOR)
            clip = surface.get_clip()
            surface.set_clip(rect)
            for offset in range(-rect.height, rect.width, _HATCH_SPACING):
                start = (rect.left + offset, rect.bottom)
                end = (rect.left + offset + rect.height, rect.top)
                pygame.draw.line(surface, RESTRICTED_COLOR, start, end, 2)
            surface.set_clip(clip)
            pygame.draw.rect(surface, RESTRICTED_COLOR, rect, 2)
            self._label(surface, region.name, (rect.left + 2, rect.top + 2), TEXT_COLOR)
        for checkpoint in mission.checkpoints:
            color = VISITED_COLOR if checkpoint.name in visited else CHECKPOINT_COLOR
            rect = self._band(surface, checkpoint.start, checkpoint.end,
                              checkpoint.lane, checkpoint.lane)
            self._fill(surface, rect, color)
            pygame.draw.rect(surface, color, rect, 2)
            self._label(surface, checkpoint.name, (rect.left + 2, rect.top + 2), TEXT_COLOR)
        goal = mission.goal
        low, high = goal.lanes if goal.lanes is not None else (0, mission.road.lanes - 1)
        goal_end = min(goal.end, mission.road.length)
        rect = self._band(surface, goal.start, goal_end, low, high)
        self._fill(surface, rect, GOAL_COLOR)
        line = pygame.Rect(rect.left, rect.top, max(surface.pix(1.0), 2), rect.height)
        pygame.draw.rect(surface, GOAL_COLOR, line)
        self._label(surface, "GOAL", (rect.left + 4, rect.top + 2), TEXT_COLOR)

    def _draw_command(self, surface: WorldSurface) -> None:
        ego = self.env.vehicle
        lane = int(ego.target_lane_index[2])
        y = lane * self.env.mission.road.lane_width
        x = float(ego.position[0]) + _MARKER_AHEAD
        tip = surface.pos2pix(x + 3.0, y)
        back_left = surface.pos2pix(x, y - 1.2)
        back_right = surface.pos2pix(x, y + 1.2)
        pygame.draw.polygon(surface, COMMAND_COLOR, [tip, back_left, back_right])

    def _draw_hud(self, surface: WorldSurface, state: WorldState) -> None:
        text = (
            f"cmd lane {state.target_lane} @ {state.target_speed:.1f} m/s   "
            f"t {state.time:.1f} s   fuel {state.fuel:.3f} L   "
            f"visited {','.join(sorted(state.visited)) or '-'}"
        )
        self._label(surface, text, (4, 4), COMMAND_COLOR)
