"""Cost of one successor prediction, and the lane-change timing the model implies.

Prints, for an H-period prediction (default H = 4, 15 frames of 1/15 s each)
of one command and of 8 candidate commands, the median and p99 time per call of
  (a) the numpy reference (`rtaa.model.reference`),
  (b) the CasADi Function called with numpy arguments,
  (c) the buffer hot path (`SuccessorPredictor`) on CasADi's SX virtual machine,
  (d) the buffer hot path on the function compiled with the system C compiler;
then, from highway-env's own `ControlledVehicle`, the time for the lane index
to change after a one-lane change command from a lane centre and the time to
complete it (|y − target| < 0.1 m), against `VehicleParams.lane_change_time`.

    .venv/bin/python bench/model_eval.py [--calls 2000] [--horizon 4]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.controller import ControlledVehicle

from rtaa.model import SuccessorPredictor, VehicleModel
from rtaa.model.reference import reference_successors
from rtaa.spec.mission import VehicleParams

STATE = np.array([100.0, 4.0, 0.0, 25.0, 0.0])
CANDIDATES = np.array([[lane, speed] for lane in (0, 1, 2, 3) for speed in (20.0, 30.0)])


def time_calls(call: Callable[[], object], calls: int) -> tuple[float, float]:
    """(median, p99) of `calls` timed calls after a warm-up, µs."""
    for _ in range(min(100, calls)):
        call()
    samples = []
    for _ in range(calls):
        started = time.perf_counter_ns()
        call()
        samples.append((time.perf_counter_ns() - started) / 1000)
    return statistics.median(samples), float(np.percentile(samples, 99))


def contenders(
    model: VehicleModel, horizon: int, n: int
) -> list[tuple[str, Callable[[], object]]]:
    """The four ways to predict the successors of the first `n` candidates."""
    commands = CANDIDATES[:n]
    states = np.tile(STATE, (n, 1))
    function = model.successors(horizon, n)
    vm = SuccessorPredictor(model, horizon, n)
    started = time.perf_counter()
    compiled = SuccessorPredictor(model, horizon, n, jit=True)
    build = time.perf_counter() - started
    return [
        ("(a) numpy reference",
         lambda: reference_successors(states, commands, horizon, model.config)),
        ("(b) CasADi Function, numpy arguments", lambda: function(STATE, commands.T)),
        ("(c) buffer hot path, SX virtual machine", lambda: vm.predict(STATE, commands)),
        (f"(d) buffer hot path, compiled ({build:.1f} s build)",
         lambda: compiled.predict(STATE, commands)),
    ]


def prediction_costs(horizon: int, calls: int) -> None:
    """Print the cost table for one and for eight candidates."""
    model = VehicleModel()
    print(f"one prediction, H = {horizon} periods × {model.config.frames_per_step} frames, "
          f"{calls} calls (µs)")
    print(f"{'method':44} {'N':>3} {'median':>9} {'p99':>9}")
    for n in (1, len(CANDIDATES)):
        for name, call in contenders(model, horizon, n):
            median, p99 = time_calls(call, calls)
            print(f"{name:44} {n:3d} {median:9.1f} {p99:9.1f}")
    states = np.tile(STATE, (len(CANDIDATES), 1))
    predicted = SuccessorPredictor(model, horizon, len(CANDIDATES)).predict(STATE, CANDIDATES)
    worst = np.abs(predicted - reference_successors(states, CANDIDATES, horizon, model.config))
    print(f"max |hot path − numpy reference| over the 8 candidates: {worst.max():.1e}")


def lane_change(speed: float, dt: float = 1 / 15) -> tuple[float, float]:
    """(time to lane-index change, time to |y − target| < 0.1 m), s, in highway-env."""
    road = Road(RoadNetwork.straight_road_network(4), np_random=np.random.RandomState(0),
                record_history=False)
    ego = ControlledVehicle(road, road.network.get_lane(("0", "1", 1)).position(0, 0), 0, speed)
    road.vehicles.append(ego)
    ego.target_lane_index, ego.target_speed = ("0", "1", 2), speed
    index_time = done_time = None
    for frame in range(1, 300):
        road.act()
        road.step(dt)
        if index_time is None and ego.lane_index[2] == 2:
            index_time = frame * dt
        if done_time is None and abs(ego.position[1] - 8.0) < 0.1:
            done_time = frame * dt
    assert index_time is not None and done_time is not None
    return index_time, done_time


def lane_change_times() -> None:
    """Print lane-change timing at the brief's speeds and the minimum over 5–40 m/s."""
    bound = VehicleParams().lane_change_time
    print(f"\nlane change by one lane from a lane centre (highway-env, 15 Hz); "
          f"documented lower bound {bound} s")
    print(f"{'speed m/s':>9} {'index changes s':>16} {'completed s':>12} {'bound holds':>12}")
    for speed in (20.0, 25.0, 30.0):
        index_time, done_time = lane_change(speed)
        print(f"{speed:9.0f} {index_time:16.3f} {done_time:12.3f} {index_time >= bound!s:>12}")
    scan = {speed: lane_change(speed)[0] for speed in np.arange(5.0, 40.5, 1.0)}
    fastest = min(scan, key=scan.__getitem__)
    print(f"fastest index change over 5–40 m/s: {scan[fastest]:.3f} s at {fastest:.0f} m/s")


def main() -> None:
    """Run both measurements."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--horizon", type=int, default=4)
    args = parser.parse_args()
    prediction_costs(args.horizon, args.calls)
    lane_change_times()


if __name__ == "__main__":
    main()
