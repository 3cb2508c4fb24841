"""The DQN pilot: its spaces as documented, the gymnasium env it trains in, the shipped
network and its numpy forward pass against Stable-Baselines3, `--policy` only with
`--trust`, and a short DQN episode guarded by the RTAA monitor."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from shared import ROOT, SPECS
from typer.testing import CliRunner

from rtaa.cli import app
from rtaa.errors import ConfigError
from rtaa.model.command import Command
from rtaa.sim import MissionEnv, OtherVehicles, WorldState
from rtaa.sim.dqn import (
    MAX_FILE_BYTES,
    DqnPlanner,
    PolicyError,
    QNetwork,
    Sb3Planner,
    shipped_network,
)
from rtaa.sim.pilot_env import PilotEnv
from rtaa.sim.planner import PLANNERS, RulePlanner
from rtaa.sim.policy import (
    PILOT_ACTIONS,
    SPEED_LEVELS,
    PilotObservation,
    action_command,
    next_checkpoint,
)
from rtaa.sim.runner import Episode, RunSettings
from rtaa.spec.compile import load_mission

LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
SHIPPED = ROOT / "rtaa" / "sim" / "data" / "dqn.npz"
NETWORK = SHIPPED
"""The network the fixture was recorded with (bench/train_dqn.py exports both)."""
FIXTURE = ROOT / "tests" / "data" / "dqn_observations.npz"

runner = CliRunner()


@pytest.fixture(scope="module")
def adjacent():
    return load_mission(SPECS / "adjacent_early.mission")


@pytest.fixture(scope="module")
def fixture():
    with np.load(FIXTURE, allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def state(**changes) -> WorldState:
    """A hand-made world: the ego in lane 1 at x = 100 m, one vehicle 20 m ahead in lane 2."""
    values = dict(
        time=4.0, fuel=0.011, x=100.0, y=4.5, heading=0.0, speed=20.0, lane=1, target_lane=1,
        target_speed=20.0,
        others=OtherVehicles.from_rows([(120.0, 8.0, 18.0, 18.0, 0.0, 2),
                                        (400.0, 0.0, 18.0, 18.0, 0.0, 0)]),
        visited=frozenset(), goal_reached=False,
    )  # fmt: skip
    values.update(changes)
    return WorldState(**values)


# --- the spaces ----------------------------------------------------------------


def test_observation_has_the_documented_layout(adjacent):
    observer = PilotObservation(adjacent)
    obs = observer.encode(state())
    assert observer.size == obs.size == 63
    assert obs.dtype == np.float32 and observer.space().contains(obs)
    # ego: speed / 40, offset / lane width, heading, held change, left, right, position
    np.testing.assert_allclose(obs[:7], [0.5, 0.125, 0.0, 0.0, 1.0, 1.0, -1 / 3], atol=1e-6)
    # the nearest vehicle (20 m ahead, one lane right, 2 m/s slower); the one 300 m ahead
    # is out of range, so the second row is absent
    np.testing.assert_allclose(obs[7:12], [1.0, 0.2, 3.5 / 12, -0.1, 0.0], atol=1e-6)
    assert not obs[12:47].any()
    # next checkpoint A (lane 0, 200..260 m), no deadline
    np.testing.assert_allclose(obs[47:52], [1.0, -1 / 3, 0.5, 0.8, 1.0], atol=1e-6)
    # goal at 850 m of a 1000 m road, any lane; 4 s of 55 s and 0.011 L of 0.11 L used
    np.testing.assert_allclose(obs[52:56], [0.75, 0.0, 1 - 4 / 55, 0.9], atol=1e-6)
    # restricted R1 (lanes 2..3 from 500 m): lanes 2 and 3 are 400 m away (saturated);
    # lanes 1 − 3 and 1 − 2 are off the road
    np.testing.assert_allclose(obs[56:63], [-1, -1, 1, 1, 1, 1, -1], atol=1e-6)


def test_observation_sees_a_restricted_stretch_ahead_and_inside(adjacent):
    observer = PilotObservation(adjacent)
    near = observer.encode(state(x=420.0, lane=2, target_lane=2, y=8.0, visited={"A", "B"}))
    # lane 2 (d = 0) and lane 3 (d = +1) restricted from 500 m: 80 m / 200 m
    np.testing.assert_allclose(near[56:63], [-1, 1, 1, 0.4, 0.4, -1, -1], atol=1e-6)
    inside = observer.encode(state(x=550.0, lane=1, y=4.0, visited={"A", "B"}))
    np.testing.assert_allclose(inside[56:63], [-1, -1, 1, 1, 0, 0, -1], atol=1e-6)
    # no checkpoint left: its block says absent
    np.testing.assert_allclose(inside[47:52], [0, 0, 1, 1, 1])


def test_next_checkpoint_follows_the_order(adjacent):
    assert next_checkpoint(adjacent, state()).name == "A"
    assert next_checkpoint(adjacent, state(visited=frozenset({"A"}))).name == "B"
    assert next_checkpoint(adjacent, state(x=450.0, visited=frozenset({"A"}))) is None


def test_actions_are_lane_moves_times_speed_levels(adjacent):
    assert len(PILOT_ACTIONS) == 12
    limit = adjacent.road.speed_limit
    assert action_command(4, state(), adjacent) == Command(1, SPEED_LEVELS[1] * limit)
    assert action_command(3, state(), adjacent) == Command(0, SPEED_LEVELS[1] * limit)
    assert action_command(11, state(), adjacent) == Command(2, SPEED_LEVELS[3] * limit)
    # clipped to the road, and to one lane from the current lane
    assert action_command(0, state(lane=0, target_lane=0, y=0.0), adjacent).target_lane == 0
    assert action_command(2, state(lane=1, target_lane=2), adjacent).target_lane == 2
    with pytest.raises(ConfigError, match="0 … 11"):
        action_command(12, state(), adjacent)


@pytest.mark.sim
def test_pilot_env_passes_gymnasiums_checker():
    missions = [load_mission(SPECS / f"{name}.mission") for name in LAYOUTS]
    env = PilotEnv(missions, traffic_scales=(1.0, 2.0))
    check_env(env, skip_render_check=True)


@pytest.mark.sim
def test_pilot_env_randomizes_layouts_and_traffic_and_names_its_reward_terms():
    missions = [load_mission(SPECS / f"{name}.mission") for name in LAYOUTS]
    env = PilotEnv(missions, traffic_scales=(1.0, 2.0))
    seen = set()
    env.reset(seed=0)
    for _ in range(16):
        _, info = env.reset()
        seen.add((info["mission"], info["vehicles"]))
    assert {m for m, _ in seen} == set(LAYOUTS) and {v for _, v in seen} == {15, 30}
    _, reward, _, _, info = env.step(4)
    terms = info["reward_terms"]
    assert set(terms) == {
        "progress", "checkpoint", "success", "failure", "fuel", "time", "shaping"
    }
    assert math.isclose(reward, sum(terms.values())) and terms["progress"] > 0
    # The time term charges the decision's share of the time budget.
    mission = env.mission
    share = mission.monitor.step / mission.budget.time
    assert math.isclose(terms["time"], -env.reward_terms.time * share)


# --- the shipped network ---------------------------------------------------------


@pytest.fixture(scope="module")
def network():
    return QNetwork.load(NETWORK)


def test_shipped_network_is_small_float32_and_loads_without_pickle():
    assert SHIPPED.stat().st_size <= MAX_FILE_BYTES
    with np.load(SHIPPED, allow_pickle=False) as data:
        assert all(data[n].dtype == np.float32 for n in data.files if n != "format")
    network = shipped_network()
    assert network.actions == len(PILOT_ACTIONS)
    assert network.inputs == PilotObservation(load_mission(SPECS / "adjacent_early.mission")).size


def test_numpy_forward_pass_picks_sb3s_actions_on_recorded_observations(fixture, network):
    """The fixture holds observations the trained policy met, with the Q-values and actions
    Stable-Baselines3 computed for them at export time (bench/train_dqn.py)."""
    obs = fixture["observations"]
    assert len(obs) >= 1000
    np.testing.assert_allclose(network.q_values(obs), fixture["q_values"], rtol=1e-4, atol=1e-4)
    assert (network.act(obs) == fixture["actions"]).all()
    assert len(np.unique(fixture["actions"])) > 1


def test_numpy_forward_pass_matches_a_live_sb3_policy(fixture, network):
    torch = pytest.importorskip("torch", reason="the live comparison needs rtaa[learn] (torch)")
    sb3 = pytest.importorskip(
        "stable_baselines3", reason="the live comparison needs rtaa[learn] (Stable-Baselines3)"
    )
    missions = [load_mission(SPECS / "adjacent_early.mission")]
    model = sb3.DQN("MlpPolicy", PilotEnv(missions), policy_kwargs={"net_arch": [128, 128]},
                    learning_starts=10**9, seed=0, device="cpu")  # fmt: skip
    linear = [m for m in model.q_net.q_net if isinstance(m, torch.nn.Linear)]
    with torch.no_grad():
        for layer, w, b in zip(linear, network.weights, network.biases, strict=True):
            layer.weight.copy_(torch.tensor(w))
            layer.bias.copy_(torch.tensor(b))
    obs = fixture["observations"]
    actions, _ = model.predict(obs, deterministic=True)
    assert (network.act(obs) == actions).all()
    assert (QNetwork.from_sb3(model).act(obs) == actions).all()


def test_a_q_network_file_that_is_not_one_is_a_policy_error(tmp_path):
    bad = tmp_path / "bad.npz"
    np.savez(bad, w0=np.zeros((2, 2), np.float32))
    with pytest.raises(PolicyError, match="not an rtaa-dqn-1"):
        QNetwork.load(bad)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, format=np.array("rtaa-dqn-1"), w0=np.array([object()]), b0=np.zeros(1))
    with pytest.raises(PolicyError, match="cannot read"):
        QNetwork.load(pickled)
    with pytest.raises(PolicyError, match="do not fit"):
        QNetwork((np.zeros((3, 4), np.float32),), (np.zeros(2, np.float32),))


def test_a_network_for_other_spaces_is_refused(adjacent):
    small = QNetwork((np.zeros((12, 5), np.float32),), (np.zeros(12, np.float32),))
    with pytest.raises(PolicyError, match="5 inputs"):
        DqnPlanner(adjacent, small)


# --- the planner ---------------------------------------------------------------------


@pytest.mark.sim
def test_dqn_is_a_registered_planner_that_is_not_the_rule_planner(adjacent, network):
    assert PLANNERS["dqn"] is DqnPlanner
    env = MissionEnv(adjacent, seed=0)
    dqn, rule = DqnPlanner(adjacent, network), RulePlanner(adjacent)
    differ = 0
    for _ in range(15):
        s = env.world_state()
        differ += dqn.plan(s) != rule.plan(s)
        _, _, terminated, truncated, _ = env.step(rule.plan(s))
        if terminated or truncated:
            break
    assert differ > 0


@pytest.mark.sim
def test_dqn_episode_guarded_by_rtaa_runs(network):
    mission = load_mission(SPECS / "adjacent_early.mission")
    settings = RunSettings(schedule="checkpoint_persistent", seed=0, steps=4, monitor="rtaa")
    result = Episode(mission, settings, planner=DqnPlanner(mission, network)).run()
    assert result.steps == 4
    assert all(isinstance(r.nominal, Command) for r in result.records)
    assert all(r.decision is not None for r in result.records)


# --- a user's own SB3 model ------------------------------------------------------


def test_sb3_policy_is_refused_without_trust(adjacent, tmp_path):
    with pytest.raises(PolicyError, match="unpickles code"):
        Sb3Planner(adjacent, tmp_path / "model.zip")


def test_cli_refuses_a_policy_without_trust(tmp_path):
    model = tmp_path / "model.zip"
    model.write_bytes(b"not read")
    result = runner.invoke(
        app, ["run", str(SPECS / "adjacent_early.mission"), "--policy", str(model), "-q"]
    )
    assert result.exit_code == 2
    assert "--trust" in result.output and "arbitrary code" in result.output
    assert "Traceback" not in result.output


def test_cli_names_an_unknown_planner_and_an_unloadable_policy(tmp_path):
    spec = str(SPECS / "adjacent_early.mission")
    result = runner.invoke(app, ["run", spec, "--planner", "dqx", "-q"])
    assert result.exit_code == 2 and "did you mean 'dqn'" in result.output
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"not a zip")
    result = runner.invoke(app, ["run", spec, "--policy", str(bad), "--trust", "-q"])
    assert result.exit_code == 2 and "Traceback" not in result.output


def test_cli_help_warns_that_a_policy_runs_code():
    result = runner.invoke(app, ["run", "--help"], terminal_width=200)
    assert "--trust" in result.output and "arbitrary code" in " ".join(result.output.split())


@pytest.mark.sim
def test_cli_runs_the_dqn_guarded_by_rtaa():
    result = runner.invoke(app, ["run", str(SPECS / "adjacent_early.mission"), "--planner", "dqn",
                                 "--faults", "checkpoint_persistent", "--monitor", "rtaa",
                                 "--steps", "3", "-q"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "planner dqn" in result.output


def test_a_trusted_sb3_model_drives(adjacent, tmp_path):
    sb3 = pytest.importorskip(
        "stable_baselines3", reason="loading an SB3 model needs rtaa[learn] (Stable-Baselines3)"
    )
    model = sb3.DQN("MlpPolicy", PilotEnv([adjacent]), policy_kwargs={"net_arch": [16]},
                    seed=0, device="cpu")  # fmt: skip
    model.save(tmp_path / "mine.zip")
    planner = Sb3Planner(adjacent, tmp_path / "mine.zip", trust=True)
    command = planner.plan(state())
    assert isinstance(command, Command) and 0 <= command.target_lane <= 2


def test_the_dqn_drives_without_importing_torch():
    """What `rtaa run --planner dqn` loads: rtaa's numpy forward pass, not torch."""
    code = (
        "import sys\n"
        "from rtaa.sim.dqn import DqnPlanner, QNetwork\n"
        "from rtaa.sim import MissionEnv\n"
        "from rtaa.spec.compile import load_mission\n"
        f"m = load_mission({str(SPECS / 'adjacent_early.mission')!r})\n"
        "env = MissionEnv(m, seed=0)\n"
        f"DqnPlanner(m, QNetwork.load({str(NETWORK)!r})).plan(env.world_state())\n"
        "assert 'torch' not in sys.modules and 'stable_baselines3' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_without_a_shipped_dqn_the_cli_says_so(monkeypatch):
    import rtaa.sim.dqn as dqn

    monkeypatch.setattr(dqn, "SHIPPED", "absent.npz")  # an install without the weights
    dqn.shipped_network.cache_clear()
    try:
        result = runner.invoke(app, ["run", str(SPECS / "adjacent_early.mission"), "--planner",
                                     "dqn", "-q"])  # fmt: skip
    finally:
        dqn.shipped_network.cache_clear()
    assert result.exit_code == 2 and "no trained DQN is shipped" in result.output
