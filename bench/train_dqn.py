"""Train the DQN pilot with Stable-Baselines3 and export it for rtaa's numpy forward pass.

Usage (needs the optional extra: pip install -e '.[learn]'):

    python bench/train_dqn.py [--steps 50000] [--minutes 55] [--seed 0] [--envs 2]
                              [--simulation-frequency 5] [--traffic-scales 1 1.5]
                              [--out bench/out/dqn] [--export rtaa/sim/data/dqn.npz]
                              [--fixture tests/data/dqn_observations.npz]

The world: `rtaa.sim.pilot_env.PilotEnv` over the three shipped layouts
(specs/adjacent_early, opposite_late, staggered_mid), each episode drawing a
layout, a world seed and a traffic scale (--traffic-scales: ×1 or ×1.5 the spec's
vehicle count) from the env's generator (seeded with --seed + env index). The
training world is simulated at --simulation-frequency (5 Hz: 5 frames per 1 s
decision instead of the spec's 15, as highway-env's own ``highway-fast-v0`` trains
3× faster); every evaluation, and so the choice of the exported network, drives
the spec's own world (15 Hz). The pilot's spaces
are `rtaa.sim.policy`'s: 63 normalised observations (ego, the 8 nearest
vehicles' kinematics, next checkpoint, goal, budget left, restricted stretches
ahead per lane) and 12 discrete commands (lane −1/0/+1 × 4 speed levels).

The reward (`rtaa.sim.pilot_env.PilotReward`, per decision):
  + 2.0 × fraction of the start-to-goal distance gained     (progress)
  + 0.5 per checkpoint newly visited                        (checkpoints)
  + 2.0 on mission success
  − 2.0 on a collision or a restricted entry, − 1.5 on any other failure
    (missed checkpoint, deadline, order, time or fuel budget, off-road)
  − 0.5 × fraction of the fuel budget burnt                 (budget)
  − 2.0 × fraction of the time budget used                  (budget: with the
    progress term, a decision gains exactly when the ego is on the pace that
    reaches the goal within the time budget)
  + γΦ(s′) − Φ(s), a potential-based shaping (it leaves the optimal policy as it
    is): Φ charges the lane distance to the next checkpoint as it nears, and
    nearness to a restricted stretch of the ego's own lane.

DQN (MlpPolicy, two hidden layers of 128 ReLU units, γ = 0.95, Adam 5e-4, replay
100k, batch 64, one gradient step per vector step (--envs transitions), target
update every 1,000 steps, ε 1 → 0.05 over the first 30 % of --steps).
Training stops at --steps or after --minutes of wall time, whichever comes
first. Every --eval-every steps (25,000) the greedy policy drives 6
fixed evaluation episodes per layout (seeds 1000–1005, the spec's traffic; not
the acceptance seeds 0–9 of bench/dqn_fault_free.py); the network with the best
evaluation success (the later one on a tie) is the one exported.

Exported: the Q-network as float32 ``.npz`` (--export; `rtaa.sim.dqn.QNetwork`),
with the learning curve beside it (``dqn_curve.png``: episode reward and success
against steps, and the evaluations) and the run's summary (``dqn_train.json``:
settings, wall time, load, final mean episode reward); ≥ 1,000 observations the
policy met, with SB3's Q-values and actions, as the test fixture (--fixture)
that tests/test_dqn.py compares the numpy forward pass with. Written to --out:
``model.zip`` (the SB3 model of the best evaluation) and ``curve.csv`` (every
episode and evaluation).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path
from typing import Any, cast

import numpy as np
from gymnasium.spaces import Discrete

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"
LAYOUTS = ("adjacent_early", "opposite_late", "staggered_mid")
EVAL_SEEDS = tuple(range(1000, 1006))
"""Evaluation seeds for model selection (disjoint from the acceptance seeds 0–9)."""


def parse_args() -> argparse.Namespace:
    """Command-line settings."""
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=50_000, help="most environment steps")
    p.add_argument("--minutes", type=float, default=55.0, help="most wall-clock minutes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--envs", type=int, default=2, help="parallel environments (processes)")
    p.add_argument("--eval-every", type=int, default=25_000, help="steps between evaluations")
    p.add_argument("--out", type=Path, default=ROOT / "bench" / "out" / "dqn")
    p.add_argument("--export", type=Path, default=ROOT / "rtaa" / "sim" / "data" / "dqn.npz")
    p.add_argument("--fixture", type=Path, default=ROOT / "tests" / "data" / "dqn_observations.npz")
    p.add_argument("--fixture-size", type=int, default=1200)
    p.add_argument("--simulation-frequency", type=float, default=5.0,
                   help="training world's frames per second (evaluation uses the spec's)")
    p.add_argument("--traffic-scales", type=float, nargs="+", default=[1.0, 1.5],
                   help="multiples of the spec's vehicle count drawn per training episode")
    return p.parse_args()


def missions(frequency: float | None = None) -> list[Any]:
    """The three shipped layouts, compiled; with `frequency`, simulated at that many Hz
    (a training world, as highway-env's ``highway-fast-v0``: fewer frames per decision)."""
    from dataclasses import replace

    from rtaa.spec.compile import load_mission

    loaded = [load_mission(SPECS / f"{name}.mission") for name in LAYOUTS]
    if frequency is None:
        return loaded
    return [replace(m, simulation=replace(m.simulation, frequency=frequency)) for m in loaded]


def make_env(seed: int, frequency: float, scales: tuple[float, ...]) -> Any:
    """A monitored `PilotEnv` factory over the layouts at `frequency` Hz and traffic `scales`,
    seeded."""

    def build() -> Any:
        from stable_baselines3.common.monitor import Monitor

        from rtaa.sim.pilot_env import PilotEnv

        env = PilotEnv(missions(frequency), traffic_scales=scales)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        return Monitor(env, info_keywords=("success", "cause"))

    return build


def evaluate(model: Any, seeds: tuple[int, ...] = EVAL_SEEDS) -> float:
    """Greedy mission success of `model` on every layout at `seeds` (the spec's traffic)."""
    from rtaa.sim.env import MissionEnv
    from rtaa.sim.policy import PilotObservation, action_command

    wins = runs = 0
    for mission in missions():
        env, observer = MissionEnv(mission), PilotObservation(mission)
        for seed in seeds:
            env.reset(seed=seed)
            while True:
                state = env.world_state()
                action, _ = model.predict(observer.encode(state), deterministic=True)
                _, _, terminated, truncated, info = env.step(
                    action_command(int(action), state, mission)
                )
                if terminated or truncated:
                    break
            wins += bool(info["success"])
            runs += 1
    return wins / runs


class Progress:
    """An SB3 callback: records finished episodes, evaluates, keeps the best, stops in time."""

    def __init__(self, args: argparse.Namespace, started: float) -> None:
        from stable_baselines3.common.callbacks import BaseCallback

        outer = self
        self.args, self.started = args, started
        self.episodes: list[tuple[int, float, int, float]] = []
        """(step, reward, success, wall s) of every finished training episode."""
        self.evaluations: list[tuple[int, float, float]] = []
        """(step, success, wall s) of every evaluation."""
        self.best = -1.0
        self.next_eval = args.eval_every

        class Callback(BaseCallback):
            def _on_step(self) -> bool:
                return outer.on_step(self.model, self.num_timesteps, self.locals["infos"])

        self.callback = Callback()

    def on_step(self, model: Any, step: int, infos: list[dict[str, Any]]) -> bool:
        wall = time.perf_counter() - self.started
        for info in infos:
            if "episode" in info:
                ep = info["episode"]
                self.episodes.append((step, float(ep["r"]), int(bool(info["success"])), wall))
        if step >= self.next_eval:
            self.next_eval += self.args.eval_every
            self.evaluate(model, step)
        return wall < 60.0 * self.args.minutes

    def evaluate(self, model: Any, step: int) -> None:
        success = evaluate(model)
        wall = time.perf_counter() - self.started
        self.evaluations.append((step, success, wall))
        recent = [r for _, r, _, _ in self.episodes[-100:]]
        print(
            f"step {step:7d}  {wall / 60:5.1f} min  episodes {len(self.episodes):5d}  "
            f"mean reward (last 100) {np.mean(recent) if recent else float('nan'):6.2f}  "
            f"eval success {success:.2f}",
            flush=True,
        )
        if success >= self.best:
            self.best = success
            model.save(self.args.out / "model.zip")


def plot_curve(progress: Progress, path: Path) -> None:
    """Episode reward (rolling mean of 50) and evaluation success against steps, as a PNG."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 3.2), dpi=120)
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2)
    if progress.episodes:
        steps = np.array([e[0] for e in progress.episodes])
        rewards = np.array([e[1] for e in progress.episodes])
        wins = np.array([e[2] for e in progress.episodes], dtype=float)
        window = min(50, len(rewards))
        kernel = np.ones(window) / window
        left.plot(steps, rewards, ".", ms=1.5, alpha=0.3, color="0.5")
        left.plot(steps[window - 1 :], np.convolve(rewards, kernel, "valid"), color="C0")
        right.plot(steps[window - 1 :], np.convolve(wins, kernel, "valid"), color="C0",
                   label="training episodes (ε-greedy, ×1/×2 traffic)")  # fmt: skip
    if progress.evaluations:
        right.plot([e[0] for e in progress.evaluations], [e[1] for e in progress.evaluations],
                   "o-", color="C1", label="greedy evaluation (seeds 1000–1005)")  # fmt: skip
    left.set(xlabel="environment steps", ylabel="episode reward", title="reward (mean of 50)")
    right.set(xlabel="environment steps", ylabel="mission success", ylim=(-0.02, 1.02),
              title="success")  # fmt: skip
    right.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)


def write_curve_csv(progress: Progress, path: Path) -> None:
    """The recorded episodes and evaluations, one row each."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["kind", "step", "reward", "success", "wall_s"])
        for step, reward, success, wall in progress.episodes:
            w.writerow(["episode", step, f"{reward:.4f}", success, f"{wall:.1f}"])
        for step, rate, wall in progress.evaluations:
            w.writerow(["evaluation", step, "", f"{rate:.4f}", f"{wall:.1f}"])


def record_fixture(model: Any, size: int, seed: int) -> dict[str, np.ndarray]:
    """≥ `size` observations the policy meets (ε = 0.2 exploration for variety, ×1/×2
    traffic), with SB3's Q-values and deterministic actions on each."""
    import torch

    from rtaa.sim.pilot_env import PilotEnv

    env = PilotEnv(missions(), traffic_scales=(1.0, 2.0))
    rng = np.random.default_rng(seed)
    observations: list[np.ndarray] = []
    obs, _ = env.reset(seed=seed)
    while len(observations) < size:
        observations.append(obs)
        action, _ = model.predict(obs, deterministic=True)
        if rng.random() < 0.2:
            action = rng.integers(cast(Discrete, env.action_space).n)
        obs, _, terminated, truncated, _ = env.step(int(action))
        if terminated or truncated:
            obs, _ = env.reset()
    batch = np.stack(observations).astype(np.float32)
    actions, _ = model.predict(batch, deterministic=True)
    with torch.no_grad():
        q = model.q_net(torch.as_tensor(batch)).cpu().numpy().astype(np.float32)
    return {"observations": batch, "q_values": q, "actions": np.asarray(actions, np.int64)}


def main() -> None:
    """Train, plot, export."""
    args = parse_args()
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from rtaa.sim.dqn import QNetwork

    torch.set_num_threads(1)  # one core per process: the envs take the others
    args.out.mkdir(parents=True, exist_ok=True)
    scales = tuple(args.traffic_scales)
    factories = [
        make_env(args.seed + i, args.simulation_frequency, scales) for i in range(args.envs)
    ]
    vec = SubprocVecEnv(factories) if args.envs > 1 else DummyVecEnv(factories)
    model = DQN(
        "MlpPolicy", vec, learning_rate=5e-4, buffer_size=100_000, learning_starts=2_000,
        batch_size=64, gamma=0.95, train_freq=(1, "step"), gradient_steps=1,
        target_update_interval=1_000, exploration_fraction=0.3, exploration_final_eps=0.05,
        policy_kwargs={"net_arch": [128, 128]}, seed=args.seed, device="cpu", verbose=0,
    )  # fmt: skip
    started = time.perf_counter()
    progress = Progress(args, started)
    model.learn(total_timesteps=args.steps, callback=progress.callback)
    steps = model.num_timesteps
    progress.evaluate(model, steps)  # the final network competes too
    wall = time.perf_counter() - started
    vec.close()

    best = DQN.load(args.out / "model.zip", device="cpu")
    network = QNetwork.from_sb3(best)
    args.export.parent.mkdir(parents=True, exist_ok=True)
    network.save(args.export)
    fixture = record_fixture(best, args.fixture_size, args.seed + 10_000)
    args.fixture.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.fixture, **fixture)  # type: ignore[arg-type]
    agree = float(np.mean(network.act(fixture["observations"]) == fixture["actions"]))

    plot_curve(progress, args.export.with_name("dqn_curve.png"))
    write_curve_csv(progress, args.out / "curve.csv")
    recent = [r for _, r, _, _ in progress.episodes[-100:]]
    summary = {
        "steps": int(steps),
        "wall_minutes": round(wall / 60, 2),
        "episodes": len(progress.episodes),
        "final_mean_episode_reward_last_100": round(float(np.mean(recent)), 3) if recent else None,
        "best_eval_success": progress.best,
        "evaluations": progress.evaluations,
        "seed": args.seed,
        "envs": args.envs,
        "load_average_at_end": os.getloadavg(),
        "export_bytes": args.export.stat().st_size,
        "fixture_observations": len(fixture["actions"]),
        "numpy_agrees_with_sb3": agree,
    }
    args.export.with_name("dqn_train.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
