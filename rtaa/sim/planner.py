"""Mission planners: a world state (or an observation) in, a `Command` out.

`RulePlanner` is the paper's rule-based mission planner made explicit. At
every decision it

1. picks the lane the mission wants: the next checkpoint's lane (the one the
   `order` awaits, else the nearest unvisited one ahead) once it is close
   enough to need the lane changes, then the goal lanes;
2. keeps out of restricted lanes over their stretch plus a margin, looking a
   few seconds ahead, so a lane is left before its region begins;
3. moves one lane at a time towards that lane when the gaps in the target lane
   are safe, and otherwise overtakes slow leaders where the mission leaves the
   lane free;
4. cruises just under the speed limit (the budgets and deadlines want the
   time), slowing to keep a time headway to the leader in its lane and in the
   lane it is moving to.

Planners are registered by name in `PLANNERS` (a `rtaa.registry.Registry`, as
monitors and fallbacks are); a campaign asks the registry: ``"rule"`` is
`RulePlanner`, ``"dqn"`` the shipped DQN pilot (`rtaa.sim.dqn.DqnPlanner`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rtaa.errors import ConfigError
from rtaa.model.command import Command
from rtaa.registry import Registry
from rtaa.sim.dqn import DqnPlanner
from rtaa.sim.observation import ObservationLayout
from rtaa.sim.state import WorldState
from rtaa.spec.mission import Checkpoint, Mission

__all__ = ["PLANNERS", "Planner", "RulePlanner", "RulePlannerSettings", "register_planner"]


class Planner(Protocol):
    """Anything that turns the world into a nominal command u_nom; a registered planner
    class is built as ``PLANNERS.lookup(name)(mission)``."""

    def reset(self) -> None:
        """Forget everything from a previous episode."""

    def plan(self, state: WorldState | np.ndarray) -> Command:
        """The command to hold over the next decision period."""
        ...


PLANNERS: Registry[Callable[[Mission], Planner]] = Registry("planner")
"""Every registered planner class, by name: ``PLANNERS.lookup(name)(mission)``."""

register_planner = PLANNERS.register
"""Class decorator: register a planner under a name."""


@dataclass(frozen=True)
class RulePlannerSettings:
    """Tuning of `RulePlanner`; times in s, distances in m, speeds in m/s."""

    speed_margin: float = 0.5
    """Cruise this far below the speed limit."""
    lane_change_time: float = 3.0
    """Time allowed per lane change when heading for a lane (traffic may make
    the planner wait for a gap)."""
    approach_slack: float = 3.0
    """Extra time to be settled in a checkpoint's lane before its range starts."""
    quick_lane_change_time: float = 1.5
    """Time one lane change takes when the gap is there: running out of room, the
    ego slows so the changes left fit before the checkpoint's range ends."""
    approach_margin: float = 5.0
    """Be in a checkpoint's lane this far before its range ends."""
    settle_offset: float = 1.5
    """Plan the next lane change once this close to the target lane's centre."""
    restricted_margin: float = 10.0
    """Keep out of a restricted lane this far before and after its stretch."""
    leave_time: float = 3.5
    """Time given to each lane change out of a restricted lane: leave this long
    before its stretch; do not enter a lane that would have to be left sooner."""
    crawl_distance: float = 15.0
    """Distance one lane change takes when creeping out from a stop."""
    clearing_time: float = 1.5
    """Time a lane change takes to clear the lane it leaves."""
    max_speed_up: float = 2.0
    """Largest speed increase commanded in one decision."""
    comfort_braking: float = 3.0
    """Deceleration assumed when judging gaps and stopping before a restricted stretch, m/s²."""
    headway: float = 1.2
    """Time headway a lane's leader is expected to keep (values a lane's free space)."""
    standstill_gap: float = 4.0
    """Bumper-to-bumper distance kept to the leader at standstill."""
    reaction_time: float = 0.0
    """Added to the decision period as the reaction time of the safe following speed."""
    min_gap: float = 5.0
    """Lane change: bumper-to-bumper gap always required in front and behind."""
    front_gap_time: float = 0.5
    """Lane change: extra front gap, as a headway at the ego's speed."""
    rear_gap_time: float = 0.5
    """Lane change: extra rear gap, as a headway at the follower's speed."""
    merge_drop: float = 4.0
    """Waiting for a gap: drive this much slower than the vehicle blocking it."""
    overtake_gain: float = 1.0
    """Change lane to overtake only for at least this much more speed."""
    overtake_cooldown: float = 3.0
    """Wait this long after a lane change before another one to overtake."""
    lookahead: float = 80.0
    """Leaders farther than this do not slow a lane down."""
    overtake_horizon: float = 5.0
    """Free space before a lane's leader is worth its length over this time."""


@dataclass(frozen=True)
class _Vehicle:
    gap: float
    """Bumper-to-bumper distance to the ego, m (negative when alongside)."""
    speed: float


@dataclass(frozen=True)
class _Escape:
    leave_by: float
    """Position by which the ego must be out of the lane, m (inf: never)."""
    stop_at: float
    """Position to stop at if it cannot get out, m."""
    direction: int
    """-1 / +1: leave to the left / right; 0: either."""
    wall: float
    """Nearest restricted stretch of the lane, less the margin, m."""


@dataclass(frozen=True)
class _Target:
    lane: int
    """The lane the mission needs next."""
    room: float
    """Distance left before the ego must be in it, m (≤ 0: now)."""
    last: float
    """Distance left before being in it is too late, m (inf: never)."""


@register_planner("rule")
class RulePlanner:
    """The rule-based mission planner (see the module docstring for its rules)."""

    def __init__(
        self,
        mission: Mission,
        settings: RulePlannerSettings | None = None,
        *,
        layout: ObservationLayout | None = None,
    ) -> None:
        """`layout` is needed only to plan from observation vectors."""
        self.mission = mission
        self.settings = settings or RulePlannerSettings()
        self.layout = layout
        self._last_change = -math.inf

    def reset(self) -> None:
        """Forget the time of the last lane change."""
        self._last_change = -math.inf

    def plan(self, state: WorldState | np.ndarray) -> Command:
        """The command for the next decision period."""
        if isinstance(state, np.ndarray):
            if self.layout is None:
                raise ConfigError("RulePlanner needs layout= to plan from an observation")
            state = self.layout.decode(state)
        lane, cap = self._next_lane(state)
        if lane != state.target_lane:
            self._last_change = state.time
        # Never faster than what still allows a stop before a restricted stretch in
        # the lane moved to, nor than what clears the lane being left in time.
        cap = min(cap, self._stopping_cap(lane, state))
        if lane != state.lane:
            cap = min(cap, self._clearing_cap(state.lane, state))
        # Speed up gently: a gain given back a moment later still cost its fuel.
        cap = min(cap, state.speed + self.settings.max_speed_up)
        return Command(lane, min(self._speed(state, lane), cap))

    # --- what the mission needs -------------------------------------------------

    def _pending(self, s: WorldState) -> list[Checkpoint]:
        """Checkpoints still to visit whose range is not behind, in visiting order."""
        m = self.mission
        ahead = [c for c in m.checkpoints if c.name not in s.visited and c.end >= s.x]
        rank = {name: i for i, name in enumerate(m.order)}
        return sorted(ahead, key=lambda c: (rank.get(c.name, len(rank)), c.start))

    def _target(self, s: WorldState) -> _Target | None:
        """The next checkpoint's lane, else the nearest goal lane; None: any lane will do."""
        pending = self._pending(s)
        if pending:
            return _Target(pending[0].lane, pending[0].start - s.x, pending[0].end - s.x)
        goal = self.mission.goal
        if goal.lanes is None:
            return None
        nearest = min(max(s.target_lane, goal.lanes[0]), goal.lanes[1])
        return _Target(nearest, goal.start - s.x, goal.end - s.x)

    def _keeps_target(self, lane: int, target: _Target | None, s: WorldState) -> bool:
        """From `lane` the target lane can still be reached in the room left."""
        if target is None:
            return True
        cfg = self.settings
        needed = abs(lane - target.lane) * cfg.lane_change_time
        if needed == 0:
            return True
        return (needed + cfg.approach_slack) * max(s.speed, 1.0) <= target.room

    def _escape(self, lane: int, s: WorldState) -> _Escape:
        """How and by when the ego must leave `lane` before a restricted stretch.

        A lane inside a region k lanes from its edge must be left k − 1 lane
        changes before the region starts, so that the lanes in between can
        still be crossed; if that fails, the ego stops k crawl distances short,
        from where it can still creep out.
        """
        cfg, lanes = self.settings, self.mission.road.lanes
        per_lane = self._leave_distance(s)
        escape = _Escape(math.inf, math.inf, 0, math.inf)
        for r in self.mission.restricted:
            low, high = r.lanes
            if not low <= lane <= high or r.end + cfg.restricted_margin < s.x:
                continue
            ways = [(lane - low + 1, -1)] if low > 0 else []
            ways += [(high - lane + 1, 1)] if high < lanes - 1 else []
            changes, direction = min(ways, default=(1, 0))
            wall = r.start - cfg.restricted_margin
            leave_by = wall - (changes - 1) * per_lane
            stop_at = wall - changes * cfg.crawl_distance
            if leave_by < escape.leave_by:
                escape = _Escape(leave_by, min(stop_at, escape.stop_at), direction,
                                 min(wall, escape.wall))
            else:
                escape = _Escape(escape.leave_by, min(stop_at, escape.stop_at),
                                 escape.direction, min(wall, escape.wall))
        return escape

    def _leave_distance(self, s: WorldState) -> float:
        """Distance one lane change out of a restricted lane is given."""
        cfg = self.settings
        return cfg.leave_time * max(s.speed, cfg.crawl_distance / cfg.leave_time)

    def _must_leave(self, lane: int, s: WorldState) -> bool:
        """The ego in `lane` must change lanes now to keep out of a restricted stretch."""
        return self._escape(lane, s).leave_by - s.x < self._leave_distance(s)

    def _may_enter(self, lane: int, target: _Target | None, s: WorldState) -> bool:
        """`lane` is not restricted before the ego could leave it again. A checkpoint's
        lane counts from where its visit can happen."""
        start = s.x
        if target is not None and target.lane == lane:
            start = max(s.x, s.x + target.room)
        return self._escape(lane, s).leave_by - start >= self._leave_distance(s)

    # --- traffic ---------------------------------------------------------------------

    def _in_lane(self, lane: int, s: WorldState) -> np.ndarray:
        """Mask of the other vehicles whose footprint overlaps `lane`'s band."""
        width = self.mission.road.lane_width
        reach = width / 2 + self.mission.vehicle.width / 2 - 0.2
        return np.abs(s.others.y - lane * width) < reach

    def _leader(self, lane: int, s: WorldState) -> _Vehicle | None:
        """The nearest vehicle ahead in `lane`."""
        o, length = s.others, self.mission.vehicle.length
        ahead = self._in_lane(lane, s) & (o.x > s.x)
        if not np.any(ahead):
            return None
        i = int(np.argmin(np.where(ahead, o.x, np.inf)))
        return _Vehicle(gap=float(o.x[i] - s.x - length), speed=float(o.vx[i]))

    def _follower(self, lane: int, s: WorldState) -> _Vehicle | None:
        """The nearest vehicle behind (or exactly beside) in `lane`."""
        o, length = s.others, self.mission.vehicle.length
        behind = self._in_lane(lane, s) & (o.x <= s.x)
        if not np.any(behind):
            return None
        i = int(np.argmax(np.where(behind, o.x, -np.inf)))
        return _Vehicle(gap=float(s.x - o.x[i] - length), speed=float(o.vx[i]))

    def _front_ok(self, front: _Vehicle | None, v: float) -> bool:
        cfg = self.settings
        if front is None:
            return True
        closing = max(v - front.speed, 0.0)
        need = cfg.min_gap + cfg.front_gap_time * v + closing**2 / (2 * cfg.comfort_braking)
        return front.gap >= need

    def _rear_ok(self, rear: _Vehicle | None, v: float) -> bool:
        cfg = self.settings
        if rear is None:
            return True
        closing = max(rear.speed - v, 0.0)
        need = cfg.min_gap + cfg.rear_gap_time * rear.speed + closing**2 / (
            2 * cfg.comfort_braking
        )
        return rear.gap >= need

    def _safe_to_enter(self, lane: int, s: WorldState) -> bool:
        """The gaps in `lane` ahead of and behind the ego are large enough."""
        v = s.speed
        return self._front_ok(self._leader(lane, s), v) and self._rear_ok(
            self._follower(lane, s), v
        )

    def _merge_speed(self, lane: int, s: WorldState) -> float:
        """Waiting to move into `lane`: drop behind whoever blocks the gap."""
        front, rear = self._leader(lane, s), self._follower(lane, s)
        drop = self.settings.merge_drop
        if not self._front_ok(front, s.speed) and front is not None:
            return max(front.speed - drop, 0.0)
        if not self._rear_ok(rear, s.speed) and rear is not None and rear.speed >= s.speed - 1:
            return max(rear.speed - drop, 0.0)
        return math.inf

    def _lane_speed(self, lane: int, s: WorldState) -> float:
        """How fast the ego could drive in `lane` over the next seconds: its leader's
        speed, plus what the free space before that leader is worth."""
        cfg = self.settings
        leader = self._leader(lane, s)
        if leader is None or leader.gap > cfg.lookahead:
            return self._cruise()
        space = leader.gap - cfg.standstill_gap - cfg.headway * leader.speed
        return min(self._cruise(), leader.speed + max(space, 0.0) / cfg.overtake_horizon)

    # --- the decision ---------------------------------------------------------------

    def _cruise(self) -> float:
        return self.mission.road.speed_limit - self.settings.speed_margin

    def _settled(self, s: WorldState) -> bool:
        """The ego is far enough into its target lane to plan the next change."""
        offset = abs(s.y - s.target_lane * self.mission.road.lane_width)
        return offset < self.settings.settle_offset

    def _approach_cap(self, target: _Target, here: int) -> float:
        """Speed at which the lane changes still left fit before the target's range ends."""
        cfg = self.settings
        changes = abs(target.lane - here)
        room = target.last - cfg.approach_margin
        return max(room, 0.0) / (changes * cfg.quick_lane_change_time + 1.0)

    def _stopping_cap(self, lane: int, s: WorldState) -> float:
        """Speed from which the ego can still stop where it could creep out of `lane`."""
        room = self._escape(lane, s).stop_at - s.x
        return math.sqrt(2 * self.settings.comfort_braking * max(room, 0.0))

    def _clearing_cap(self, lane: int, s: WorldState) -> float:
        """Speed at which a lane change out of `lane` clears it before its restricted stretch."""
        room = self._escape(lane, s).wall - s.x
        return max(room, 0.0) / self.settings.clearing_time

    def _next_lane(self, s: WorldState) -> tuple[int, float]:
        """(lane to command, speed cap) for this decision."""
        lanes = self.mission.road.lanes
        here = s.target_lane
        target = self._target(s)
        if not self._settled(s):
            # Mid-change: finish it unless the lane turned out unsafe to enter.
            if self._safe_to_enter(here, s) or here == s.lane:
                return here, math.inf
            return s.lane, math.inf
        neighbours = [n for n in (here - 1, here + 1) if 0 <= n < lanes]
        enterable = [n for n in neighbours if self._may_enter(n, target, s)]
        if self._must_leave(here, s):
            way = here + self._escape(here, s).direction
            exits = [way] if way in neighbours and way != here else neighbours
            for n in exits:
                if self._safe_to_enter(n, s):
                    return n, math.inf
            return here, self._merge_speed(exits[0], s) if exits else math.inf
        if not self._keeps_target(here, target, s) or (
            target is not None and target.room <= 0 and here != target.lane
        ):
            assert target is not None
            step = here + (1 if target.lane > here else -1)
            cap = self._approach_cap(target, here)
            if step in enterable:
                if self._safe_to_enter(step, s):
                    return step, cap
                return here, min(cap, self._merge_speed(step, s))
            return here, cap
        return self._free_choice(s, here, target, enterable), math.inf

    def _free_choice(
        self, s: WorldState, here: int, target: _Target | None, enterable: list[int]
    ) -> int:
        """No lane change is needed yet: head for the target when it costs no speed,
        otherwise overtake a slow leader if a neighbour is clearly faster."""
        if s.time - self._last_change < self.settings.overtake_cooldown:
            return here
        current = self._lane_speed(here, s)
        options = [n for n in enterable if self._keeps_target(n, target, s)]
        if target is not None and target.lane != here:
            step = here + (1 if target.lane > here else -1)
            keeps_speed = step in options and self._lane_speed(step, s) >= current - 0.5
            if keeps_speed and self._safe_to_enter(step, s):
                return step
        best, best_speed = here, current + self.settings.overtake_gain
        for n in options:
            speed = self._lane_speed(n, s)
            if speed >= best_speed and self._safe_to_enter(n, s):
                best, best_speed = n, speed
        return best

    def _speed(self, s: WorldState, lane: int) -> float:
        """Cruise, capped by a safe following speed behind the leader in the current
        lane and in the lane moved to.

        The cap is Gipps' safe speed: from it the ego, reacting one decision period
        late and braking at `comfort_braking`, still stops `standstill_gap` behind a
        leader that brakes as hard.
        """
        cfg = self.settings
        b, tau = cfg.comfort_braking, self.mission.monitor.step + cfg.reaction_time
        target = self._cruise()
        for band in {s.lane, lane}:
            leader = self._leader(band, s)
            if leader is None:
                continue
            room = leader.gap - cfg.standstill_gap
            v_l = max(leader.speed, 0.0)
            root = (b * tau) ** 2 + v_l**2 + 2 * b * room
            safe = -b * tau + math.sqrt(root) if root > 0 else 0.0
            # Close in on a slow leader gradually: speeding up only to brake again
            # burns fuel (the fuel model charges v·a for every acceleration).
            target = min(target, safe, self._lane_speed(band, s))
        return float(min(max(target, 0.0), self._cruise()))


register_planner("dqn")(DqnPlanner)
