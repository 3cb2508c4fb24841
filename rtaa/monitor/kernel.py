"""The successor-safe monitor's hot path: one compiled CasADi Function on buffers.

`AdmissibilityKernel` evaluates, for a command per simulation frame over the
horizon (a command held over the horizon is that command repeated; a fallback's
`CommandPlan` gives its own rows, `CommandPlan.per_frame`):

1. every simulation frame of the ego's prediction — the shared model's `frame`
   Function (`rtaa.model.VehicleModel`) accumulated over F frames per period,
   each frame toward the lane the world executes (its command's lane, at most
   one lane from the lane the *period* starts in, as `VehicleModel.step` and
   the world's `executable_lane` take it), so the decision-instant successors
   x̂_{t+k} are its frames kF − 1;
2. S_p at every predicted frame against the other vehicles' reachable sets,
   for all vehicles and all frames at once: the worst-case gap, TTC, road
   margin and (responsibility-aware traffic) RSS safe distance, and the first
   frame with a violated predicate, reported at its period's k (the same
   definitions as `rtaa.monitor.admissible` / `rtaa.model.reachable`, which
   the tests hold this to). Checking only the successors would miss a
   collision between two of them; TTC also counts the band of the lane each
   frame drives toward;
3. for each region atom of the mission (``at`` checkpoint / goal, ``in``
   restricted region), the first frame strictly between two successors at
   which the ego enters it. Stepping the automaton at decision instants alone
   would jump over a checkpoint stretch or a restricted corner shorter than a
   period's travel; the monitor also steps it on these frames;
4. a checksum that is not finite when some input is not finite.

The mission's geometry and limits are a parameter vector, not constants, so
one compiled Function serves every mission with the same structure: the cache
key is (model configuration, H, vehicle slots, region slots); see
`rtaa.model.compiled` for the build and its on-disk cache. Vehicles are
padded to a multiple of `SLOT_BLOCK` with parked vehicles far ahead, regions
with empty ones.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import numpy.typing as npt

from rtaa.model.command import LANE_STEP
from rtaa.model.compiled import compiled, model_config, shared_model
from rtaa.model.predictor import bind_buffers
from rtaa.model.reachable import TrafficBounds
from rtaa.model.rss import rss_distance
from rtaa.model.state import MonitorInput
from rtaa.model.vehicle import ModelConfig, VehicleModel
from rtaa.monitor.admissible import gap_limit, region_atoms
from rtaa.spec.formula import AtRegion
from rtaa.spec.mission import Mission

__all__ = [
    "SLOT_BLOCK",
    "STEP_EVENT",
    "STEP_GAP",
    "STEP_LANE",
    "STEP_ROAD_MARGIN",
    "STEP_TTC",
    "AdmissibilityKernel",
    "lane_of",
]

SLOT_BLOCK = 4
"""Vehicle slots come in blocks of this many (fewer compiled variants)."""

# Columns of `AdmissibilityKernel.steps`, one row per successor k = 1..H.
STEP_GAP, STEP_TTC, STEP_ROAD_MARGIN, STEP_LANE, STEP_EVENT = range(5)

_PARKED = 1e9
"""x of an empty vehicle slot, m: far enough ahead to never matter."""

# Parameter vector: scalars, then 6 numbers per region slot. _BOUNDED: how long the
# traffic bounds hold (s, inf: always); _EXEMPTS, _SAFE: 1 when followers in the ego's
# lane are exempt / the RSS safe distance is checked; _RHO: the ego's RSS response time;
# _LAT_CONTROL: the traffic's largest sideways speed (`TrafficBounds.lateral_control_speed`);
# _OBSERVED_TTC: 1 when TTC is judged against the observed motion (`observed_ttc`).
(_LENGTH, _WIDTH, _LANE_WIDTH, _LANES, _GAP, _TTC, _MARGIN, _LIMIT,
 _ACCEL, _BRAKE, _LAT_SPEED, _LAT_OFFSET, _BOUNDED, _EXEMPTS, _SAFE, _RHO,
 _LAT_CONTROL, _OBSERVED_TTC) = range(18)
_SCALARS = 18
_REGION = 6  # start, end, low, high, kind (0: at lanes low..high, 1: overlaps y band), half width
_AT, _OVERLAPS = 0.0, 1.0


def lane_of(y: ca.SX, lane_width: ca.SX | float, lanes: ca.SX | float) -> ca.SX:
    """`rtaa.model.platform.lane_index` on CasADi expressions: the lane whose centre
    is nearest to y, a tie to the lower index, clipped to the road."""
    return ca.fmin(ca.fmax(ca.ceil(y / lane_width - 0.5), 0), lanes - 1)


def _executable_lane(y: ca.MX, lane: ca.MX, config: ModelConfig) -> ca.MX:
    """The lane a period drives toward, as `VehicleModel.step` and the world take it
    (`rtaa.model.command.executable_lane`, the current lane from y as the model
    computes it); the command's own lane when the model knows no road."""
    if config.lanes is None:
        return lane
    current = ca.fmin(ca.fmax(ca.floor(y / config.lane_width + 0.5), 0), config.lanes - 1)
    low = ca.fmax(current - LANE_STEP, 0)
    high = ca.fmin(current + LANE_STEP, config.lanes - 1)
    return ca.fmin(ca.fmax(lane, low), high)


# Columns of the per-vehicle table `_traffic` makes once per evaluation.
_X, _Y, _V, _CAP, _T_STOP, _T_CAP, _EXEMPT, _OBSERVED, _VX = range(9)
_COLUMNS = 9


def _traffic(slots: int) -> ca.Function:
    """What the reachable sets need of each vehicle and no frame changes:
    (others[slots×5], ego[5], params) → table[slots×9] = x, y, speed v, v_cap, time to a
    standstill under full braking, time to v_cap under full acceleration, exempt (1: a
    follower in the ego's lane at the decision instant, when the model exempts them),
    the observed course vx / v, and the observed vx."""
    others = ca.SX.sym("others", slots, 5)
    ego = ca.SX.sym("ego", 5)
    params = ca.SX.sym("params", _SCALARS)
    # As rtaa.model.reachable: speeds below 0 are 0, and a bound of 0 (constant
    # velocity) divides by a tiny one.
    vx = ca.fmax(others[:, 2], 0)
    v = ca.fmax(others[:, 3], 0)
    cap = ca.fmax(v, params[_LIMIT])
    stop = v / ca.fmax(params[_BRAKE], 1e-12)
    capped = (cap - v) / ca.fmax(params[_ACCEL], 1e-12)
    lane_w, lanes = params[_LANE_WIDTH], params[_LANES]
    own = lane_of(ego[1], lane_w, lanes)
    exempt = ca.logic_and(params[_EXEMPTS] > 0, lane_of(others[:, 1], lane_w, lanes) == own)
    # The lane-keeping models' progress share: the observed course (vx / v).
    observed = ca.if_else(v > 0, ca.fmin(vx / ca.fmax(v, 1e-12), 1), 1)
    table = ca.horzcat(others[:, 0], others[:, 1], v, cap, stop, capped, exempt, observed, vx)
    return ca.Function("traffic", [others, ego, params], [ca.cse(table)])


def _others_minimum(values: list[ca.SX]) -> list[ca.SX]:
    """For each entry, the minimum of all the other entries (inf when there is none):
    a running minimum from each end, 3 fmin per entry."""
    before, after = [ca.SX(math.inf)], [ca.SX(math.inf)]
    for value in values[:-1]:
        before.append(ca.fmin(before[-1], value))
    for value in values[:0:-1]:
        after.append(ca.fmin(after[-1], value))
    return [ca.fmin(b, a) for b, a in zip(before, reversed(after), strict=True)]


def _platform_step(slots: int) -> ca.Function:
    """S_p at one frame: (state[5], tau, target lane, ego deceleration, traffic[slots×9],
    params)
    → [gap, ttc, road margin, lane, violated predicate (0 none, 1 gap, 2 ttc, 3 margin,
    4 safe distance), its value].

    The quantities of rtaa.model.reachable and rtaa.monitor.admissible, in fewer
    operations (an SX ``if_else`` evaluates both branches and four more): full
    braking / acceleration lasts min(tau, bounded time, time to a standstill / to
    v_cap), a band test compares a vehicle's distance to the nearer band centre,
    and "not on a collision course" is a positive time over +0. The same values in
    exact arithmetic for a length, width and lateral reach ≥ 0; the ulps may differ.
    """
    successor = ca.SX.sym("successor", 5)
    tau = ca.SX.sym("tau")
    target = ca.SX.sym("target")
    decel = ca.SX.sym("decel")
    traffic = ca.SX.sym("traffic", slots, _COLUMNS)
    params = ca.SX.sym("params", _SCALARS)
    p = [params[i] for i in range(_SCALARS)]
    length, width, lane_w, lanes = p[_LENGTH], p[_WIDTH], p[_LANE_WIDTH], p[_LANES]
    ox, oy, v, cap = traffic[:, _X], traffic[:, _Y], traffic[:, _V], traffic[:, _CAP]
    ex, ey, ev = successor[0], successor[1], successor[3]

    # The reachable sets: bounded for tb = min(tau, bounded time), then moving at the
    # observed vx; the lower ones at the progress share c of the speed.
    tb = ca.fmin(tau, p[_BOUNDED])
    drift = traffic[:, _VX] * (tau - tb)
    v_end = ca.fmax(v - p[_BRAKE] * tb, 0)
    lateral = p[_LAT_CONTROL]
    ratio = ca.if_else(v_end > lateral, lateral / ca.fmax(v_end, 1e-12), 1)
    course = ca.if_else(lateral > 0, ca.sqrt(1 - ratio**2), traffic[:, _OBSERVED])
    braking = ca.fmin(tb, traffic[:, _T_STOP])
    x_low = ox + course * (v * braking - 0.5 * p[_BRAKE] * braking**2) + drift
    accelerating = ca.fmin(tb, traffic[:, _T_CAP])
    x_high = ox + (v * accelerating + 0.5 * p[_ACCEL] * accelerating**2
                   + cap * (tb - accelerating)) + drift
    reach = p[_LAT_OFFSET] + p[_LAT_SPEED] * tb
    speed_low = course * v_end

    # TTC's sets: these, or the observed motion (rtaa.model.reachable.NOMINAL: the lower
    # end at the observed course vx / v, the upper at the speed, no lateral reach).
    observed = p[_OBSERVED_TTC] > 0
    t_low = ca.if_else(observed, ox + traffic[:, _OBSERVED] * v * tau, x_low)
    t_high = ca.if_else(observed, ox + v * tau, x_high)
    t_speed = ca.if_else(observed, traffic[:, _OBSERVED] * v, speed_low)
    t_reach = ca.if_else(observed, 0, reach)

    # The worst cases. ahead > 0: surely ahead of the ego; behind ≥ 0: surely not ahead.
    ahead, behind = x_low - ex, ex - x_high
    # A follower in the ego's lane answers for its distance while the ego brakes no
    # harder than the traffic bound (RSS's front vehicle); a harder brake is the ego's.
    exempt = ca.logic_and(ca.logic_and(traffic[:, _EXEMPT], behind >= 0), decel <= p[_BRAKE])
    dx = ca.fmax(ca.fmax(ahead, behind) - length, 0) + ca.if_else(exempt, math.inf, 0)
    dy = ca.fmax(ca.fabs(oy - ey) - (reach + width), 0)
    gap = ca.sqrt(ca.mmin(dx**2 + dy**2))
    lane = lane_of(ey, lane_w, lanes)
    # The bands of the ego's lane and of the target lane (the same band when not changing):
    # a box meets one when its centre is nearer than band + reach, lies inside one when
    # nearer than band − reach.
    band = lane_w / 2 + width / 2
    centre = ca.fmin(ca.fabs(oy - lane * lane_w), ca.fabs(oy - target * lane_w))
    counts = centre < band + reach
    leader = ca.logic_and(counts, behind < 0)
    # TTC, on its sets.
    t_ahead = t_low - ex
    t_counts = centre < band + t_reach
    unsure = ca.logic_or(centre >= band - t_reach, t_ahead <= 0)
    sure_x = t_high + ca.if_else(unsure, math.inf, 0)
    nearest_other = ca.vertcat(*_others_minimum(ca.vertsplit(sure_x)))
    closing = ev - t_speed
    t_leader = ca.logic_and(t_counts, ex - t_high < 0)
    can = ca.logic_and(t_leader, ca.fmax(t_low, ex) <= nearest_other)
    on_course = ca.logic_and(can, closing > 0)
    # (max(x_low, ex) − ex − length)⁺ = (ahead − length)⁺ over the closing speed on a
    # collision course; otherwise 1 / +0 = inf.
    times = ca.fmax(t_ahead - length, ca.logic_not(on_course)) / ca.if_else(on_course, closing, 0)
    ttc = ca.mmin(times)
    edge = lane_w / 2 - width / 2
    margin = ca.fmin(ey + edge, (lanes - 1) * lane_w + edge - ey)
    # RSS's safe distance to every vehicle that can lead (rtaa.model.rss, the ego's
    # response: no acceleration during rho, then its tracking law's stop).
    d_min = rss_distance(ev, speed_low, p[_RHO], 0.0, math.inf, p[_BRAKE], ca)
    spare = ca.if_else(leader, ahead - length - d_min, math.inf)
    safe = ca.if_else(p[_SAFE] > 0, ca.mmin(spare), math.inf)
    # "not (value >= limit)", so that a NaN counts as violated.
    bad = [ca.logic_not(gap >= p[_GAP]), ca.logic_not(ttc >= p[_TTC]),
           ca.logic_not(margin >= p[_MARGIN]), ca.logic_not(safe >= 0)]
    code = ca.if_else(bad[0], 1, ca.if_else(bad[1], 2, ca.if_else(bad[2], 3,
                      ca.if_else(bad[3], 4, 0))))
    value = ca.if_else(bad[0], gap, ca.if_else(bad[1], ttc, ca.if_else(bad[2], margin, safe)))
    return ca.Function(
        "platform_step", [successor, tau, target, decel, traffic, params],
        [ca.cse(ca.vertcat(gap, ttc, margin, lane, code, value))],
    )


def _first_violation(n_frames: int, frames_per_step: int) -> ca.Function:
    """(codes[1×n], values[1×n]) → [k of the first violated frame (0: none), its
    predicate, its value]."""
    codes = ca.SX.sym("codes", 1, n_frames)
    values = ca.SX.sym("values", 1, n_frames)
    k, code, value = ca.SX(0), ca.SX(0), ca.SX(0)
    for j in range(n_frames - 1, -1, -1):
        hit = codes[j] > 0
        k = ca.if_else(hit, j // frames_per_step + 1, k)
        code = ca.if_else(hit, codes[j], code)
        value = ca.if_else(hit, values[j], value)
    return ca.Function("first_violation", [codes, values], [ca.cse(ca.vertcat(k, code, value))])


def _entries(frames_per_step: int, regions: int) -> ca.Function:
    """Region entries in one period: (previous state[5], frames[5×F], params) →
    (first entry frame per region [regions], earliest of them); F − 1 ... F means none."""
    previous = ca.SX.sym("previous", 5)
    frames = ca.SX.sym("frames", 5, frames_per_step)
    params = ca.SX.sym("params", _SCALARS + _REGION * regions)
    lane_w, lanes = params[_LANE_WIDTH], params[_LANES]
    states = [previous] + [frames[:, f] for f in range(frames_per_step)]
    lanes_of = [lane_of(s[1], lane_w, lanes) for s in states]
    entries = []
    for r in range(regions):
        start, end, low, high, kind, half = (params[_SCALARS + _REGION * r + i] for i in range(6))
        held = []
        for s, lane in zip(states, lanes_of, strict=True):
            at = ca.logic_and(lane >= low, lane <= high)
            overlaps = ca.logic_and(s[1] - half < high, s[1] + half > low)
            lateral = ca.if_else(kind == _AT, at, overlaps)
            held.append(ca.logic_and(ca.logic_and(s[0] >= start, s[0] <= end), lateral))
        # The period's last frame is the successor itself, which the automaton reads anyway.
        entry = ca.SX(frames_per_step)
        for f in range(frames_per_step - 2, -1, -1):
            entered = ca.logic_and(held[f + 1], ca.logic_not(held[f]))
            entry = ca.if_else(entered, f, entry)
        entries.append(entry)
    column = ca.vertcat(*entries) if entries else ca.SX(0, 1)
    earliest = ca.mmin(column) if entries else ca.SX(frames_per_step)
    column, earliest = ca.cse([column, earliest])
    return ca.Function("entries", [previous, frames, params], [column, earliest])


def _build(model: VehicleModel, horizon: int, slots: int, regions: int) -> ca.Function:
    """The kernel Function: (ego[5], commands[2×HF], others[slots×5], params) →
    (frames[5×HF], steps[5×H], events[regions×H], summary[4])."""
    cfg = model.config
    frames_per_step, dt = cfg.frames_per_step, cfg.frame_dt
    n_frames = horizon * frames_per_step
    ego = ca.MX.sym("ego", 5)
    commands = ca.MX.sym("commands", 2, n_frames)
    others = ca.MX.sym("others", slots, 5)
    params = ca.MX.sym("params", _SCALARS + _REGION * regions)
    scalars = params[:_SCALARS]

    # 1. Every frame of the prediction, from the shared model's frame Function;
    # each frame drives toward the lane the world executes: its command's lane, at
    # most one lane from the lane the period starts in.
    period = model.frame.mapaccum("period", frames_per_step)
    state, blocks, frame_lanes = ego, [], []
    for k in range(horizon):
        columns = commands[:, k * frames_per_step : (k + 1) * frames_per_step]
        lanes = _executable_lane(state[1], columns[0, :], cfg)
        block = period(state, ca.vertcat(lanes, columns[1, :]))[0]
        blocks.append(block)
        frame_lanes.append(lanes)
        state = block[:, frames_per_step - 1]
    frames = ca.horzcat(*blocks)
    instants = frames[:, ca.Slice(frames_per_step - 1, n_frames, frames_per_step)]

    # 2. S_p at every frame (TTC also counts the band of the lane each frame drives
    # to); the vehicles' table and params are shared by the H·F calls.
    traffic = _traffic(slots)(others, ego, scalars)
    platform = _platform_step(slots).map("platform", "serial", n_frames, [4, 5], [])
    tau = ca.DM(dt * np.arange(1, n_frames + 1)).T
    speeds = frames[3, :]
    decel = (ca.horzcat(ego[3], speeds[:, : n_frames - 1]) - speeds) / dt
    values = platform(frames, tau, ca.horzcat(*frame_lanes), decel, traffic, scalars)
    first = _first_violation(n_frames, frames_per_step)(values[4, :], values[5, :])

    # 3. Entries into region atoms strictly between two successors; the map hands
    # period k its F columns of `frames`.
    previous = ca.horzcat(ego, instants[:, : horizon - 1])
    entries = _entries(frames_per_step, regions).map("entries", "serial", horizon, [2], [])
    events, earliest = entries(previous, frames, params)

    # 4. NaN/inf anywhere in ego, command or others makes the sum non-finite (CasADi
    # would simplify 0·sum to 0, so the caller tests the sum itself).
    checksum = ca.sum1(ego) + ca.sum2(ca.sum1(commands)) + ca.sum1(ca.sum2(others))
    at_successors = values[:4, ca.Slice(frames_per_step - 1, n_frames, frames_per_step)]
    steps = ca.vertcat(at_successors, earliest)
    summary = ca.vertcat(first[0], first[1], checksum, first[2])
    name = f"admissibility_{horizon}_{slots}_{regions}"
    return ca.Function(
        name, [ego, commands, others, params], [frames, steps, events, summary],
        ["ego", "commands", "others", "params"], ["frames", "steps", "events", "summary"],
    )


def _blocks(count: int, block: int) -> int:
    return max(block, -(-count // block) * block)


class AdmissibilityKernel:
    """Prediction and S_p of per-frame commands over H successors, on preallocated buffers.

    `load` copies an input and a held command into the buffers (`load_plan`: a
    command per frame), `evaluate` runs the compiled Function; the results are
    views of the output buffers (`frames`, `successors`, `steps`, `events`,
    `summary`), overwritten by the next call.
    """

    def __init__(
        self,
        mission: Mission,
        horizon: int,
        vehicles: int,
        bounds: TrafficBounds | None = None,
        jit: bool = True,
    ) -> None:
        self.mission = mission
        self.config = model_config(mission)
        self.horizon = horizon
        """H: successors predicted."""
        self.frames_per_step = self.config.frames_per_step
        """F: frames per decision period."""
        self.atoms = region_atoms(mission)
        """The region atoms, in the order of `events`' columns."""
        self.slots = _blocks(vehicles, SLOT_BLOCK)
        """Vehicles the kernel holds (more need a bigger kernel)."""
        regions = _blocks(len(self.atoms), 4)
        config, slots = self.config, self.slots
        self.function = compiled(
            ("admissibility", config, horizon, slots, regions),
            lambda: _build(shared_model(config), horizon, slots, regions),
            jit,
        )
        """The (compiled) `casadi.Function`."""
        n_frames = horizon * self.frames_per_step
        self._ego = np.zeros(5)
        # (H·F, 2) in C order is CasADi's 2×HF matrix: frame j's command in column j.
        self._commands = np.zeros((n_frames, 2))
        self._lanes, self._speeds = self._commands[:, 0], self._commands[:, 1]
        self._others = np.zeros((5, self.slots))
        self._others[0, :] = _PARKED
        self._loaded = 0
        self._params = self._parameters(bounds or TrafficBounds(), regions)
        self.frames = np.zeros((n_frames, 5))
        """Every predicted frame, (H·F, 5) = (x, y, heading, speed, fuel used)."""
        self.successors = self.frames[self.frames_per_step - 1 :: self.frames_per_step]
        """x̂_{t+1..t+H}, (H, 5): a view of `frames`."""
        self.steps = np.zeros((horizon, 5))
        """Per successor: worst gap, worst TTC, road margin, lane, first event frame."""
        self.events = np.zeros((horizon, regions))
        """Per successor and region atom: the frame (0..F−2 within the period) at which
        the ego enters the atom, or ≥ F − 1 when it does not."""
        self.summary = np.zeros(4)
        """The k of the first frame with an S_p violation (0: none), its predicate
        (1 gap, 2 ttc, 3 road margin, 4 safe distance), the checksum (not finite iff an
        input is not finite) and the violated quantity at that frame."""
        self._buffer, self._evaluate = bind_buffers(
            self.function,
            (self._ego, self._commands, self._others, self._params),
            (self.frames, self.steps, self.events, self.summary),
        )

    def _parameters(self, bounds: TrafficBounds, regions: int) -> npt.NDArray[np.float64]:
        m = self.mission
        car, road, limits = m.vehicle, m.road, m.platform
        scalars = [0.0] * _SCALARS
        scalars[_LENGTH], scalars[_WIDTH] = car.length, car.width
        scalars[_LANE_WIDTH], scalars[_LANES] = road.lane_width, float(road.lanes)
        scalars[_GAP], scalars[_TTC] = gap_limit(m), limits.ttc
        scalars[_MARGIN] = limits.road_margin
        scalars[_LIMIT] = road.speed_limit
        scalars[_ACCEL], scalars[_BRAKE] = bounds.max_acceleration, bounds.max_braking
        scalars[_LAT_SPEED], scalars[_LAT_OFFSET] = bounds.lateral_speed, bounds.lateral_offset
        scalars[_BOUNDED] = bounds.bounded_time(self.config.step_duration)
        scalars[_EXEMPTS] = float(bounds.responsible_only)
        scalars[_SAFE] = float(bounds.safe_distance)
        scalars[_RHO] = self.config.gains.tau_acc
        scalars[_LAT_CONTROL] = bounds.lateral_control_speed
        scalars[_OBSERVED_TTC] = float(bounds.observed_ttc)
        table = []
        for atom in self.atoms:
            if isinstance(atom, AtRegion):
                table += [atom.start, atom.end, atom.lane_low, atom.lane_high, _AT, 0.0]
            else:
                table += [atom.start, atom.end, atom.y_low, atom.y_high, _OVERLAPS,
                          atom.half_width]
        # An empty slot: its position range is empty, so it never holds.
        table += [math.inf, -math.inf, 0.0, 0.0, _AT, 0.0] * (regions - len(self.atoms))
        return np.array(scalars + table, dtype=float)

    def load(self, inp: MonitorInput, target_lane: float, target_speed: float) -> None:
        """Copy the ego, the command (held at every frame) and the other vehicles of
        `inp` into the buffers.

        Raises ValueError when `inp` holds more vehicles than `slots`, or when the
        other vehicles' arrays differ in length.
        """
        self._lanes.fill(target_lane)
        self._speeds.fill(target_speed)
        self._load_world(inp)

    def load_plan(self, inp: MonitorInput, commands: npt.ArrayLike) -> None:
        """As `load`, with a command per frame: `commands` has shape (H·F, 2), rows
        (target_lane, target_speed) for frames 0 .. H·F − 1 (`CommandPlan.per_frame`)."""
        self._commands[:] = commands
        self._load_world(inp)

    def _load_world(self, inp: MonitorInput) -> None:
        ego = self._ego
        ego[0], ego[1], ego[2], ego[3], ego[4] = inp.x, inp.y, inp.heading, inp.speed, inp.fuel
        table = inp.others.table
        if table is None:
            raise ValueError("the other vehicles' arrays differ in length")
        n = table.shape[1]
        if n > self.slots:
            raise ValueError(f"{n} other vehicles, but the kernel has {self.slots} slots")
        others = self._others
        others[:, :n] = table  # the kernel's rows are the table's: x, y, vx, speed, heading
        if n < self._loaded:
            others[:, n : self._loaded] = 0.0
            others[0, n : self._loaded] = _PARKED
        self._loaded = n

    def evaluate(self) -> None:
        """Run the Function on the loaded buffers."""
        self._evaluate()
