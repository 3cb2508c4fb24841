"""The DQN pilot: a learned command source behind the planner interface.

`QNetwork` is a Stable-Baselines3 DQN's Q-network (an MLP with ReLU hidden
layers, as ``MlpPolicy`` builds it) as plain float32 arrays, saved in and loaded
from a ``.npz`` with ``allow_pickle=False``: loading it runs no code, and its
forward pass needs numpy only. `DqnPlanner` (registered as ``"dqn"``) drives
with the network shipped in ``rtaa/sim/data/dqn.npz``, trained by
``bench/train_dqn.py`` on the pilot's spaces (`rtaa.sim.policy`).

`Sb3Planner` drives with a user's own Stable-Baselines3 model (a ``.zip`` trained
on the same spaces). Loading such a file unpickles Python objects, which can run
arbitrary code: it is done only when the caller says ``trust=True``
(``rtaa run --policy PATH --trust``), and needs the optional extra ``rtaa[learn]``.
"""

from __future__ import annotations

import functools
import importlib.resources
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rtaa.errors import PolicyError
from rtaa.model.command import Command
from rtaa.sim.policy import PILOT_ACTIONS, PilotObservation, action_command
from rtaa.sim.state import WorldState
from rtaa.spec.mission import Mission

__all__ = [
    "FORMAT",
    "DqnPlanner",
    "QNetwork",
    "Sb3Planner",
    "shipped_network",
]

FORMAT = "rtaa-dqn-1"
"""The ``format`` entry of a Q-network file this module reads."""
SHIPPED = "dqn.npz"
"""The shipped network's file name in the package data ``rtaa/sim/data``."""
MAX_FILE_BYTES = 500_000
"""Largest Q-network file accepted (the shipped one is well under it)."""


@dataclass(frozen=True)
class QNetwork:
    """An MLP Q-network: q = W_n · relu(… relu(W_1 · obs + b_1) …) + b_n, float32."""

    weights: tuple[np.ndarray, ...]
    """Layer weights, each (outputs, inputs), as torch's ``nn.Linear`` stores them."""
    biases: tuple[np.ndarray, ...]
    """Layer biases, each (outputs,)."""

    def __post_init__(self) -> None:
        # Own float32 copies, read-only: one network is shared by every planner.
        for name in ("weights", "biases"):
            arrays = tuple(np.array(a, dtype=np.float32) for a in getattr(self, name))
            for a in arrays:
                a.flags.writeable = False
            object.__setattr__(self, name, arrays)
        if not self.weights or len(self.weights) != len(self.biases):
            raise PolicyError("a Q-network needs as many bias vectors as weight matrices (≥ 1)")
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim != 2 or b.shape != (w.shape[0],):
                raise PolicyError(f"layer {i}: weight {w.shape} and bias {b.shape} do not fit")
            if i and w.shape[1] != self.weights[i - 1].shape[0]:
                raise PolicyError(
                    f"layer {i} takes {w.shape[1]} inputs, layer {i - 1} gives "
                    f"{self.weights[i - 1].shape[0]}"
                )
            if not (np.isfinite(w).all() and np.isfinite(b).all()):
                raise PolicyError(f"layer {i} has non-finite weights")

    @property
    def inputs(self) -> int:
        """Length of the observation it reads."""
        return int(self.weights[0].shape[1])

    @property
    def actions(self) -> int:
        """Number of Q-values it returns."""
        return int(self.weights[-1].shape[0])

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values of one observation (shape (inputs,)) or a batch (shape (n, inputs))."""
        h = np.asarray(obs, dtype=np.float32)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w.T + b
            if i < last:
                h = np.maximum(h, 0.0)
        return h

    def act(self, obs: np.ndarray) -> np.ndarray | int:
        """The greedy action (argmax of the Q-values; the first on a tie, as torch's)."""
        q = self.q_values(obs)
        return int(np.argmax(q)) if q.ndim == 1 else np.argmax(q, axis=-1)

    # --- files ---------------------------------------------------------------

    def save(self, path: str | Path, **extra: np.ndarray) -> None:
        """Write the network (and `extra` numeric arrays) as an uncompressed ``.npz``."""
        arrays: dict[str, np.ndarray] = {"format": np.array(FORMAT)}
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            arrays[f"w{i}"] = w.astype(np.float32)
            arrays[f"b{i}"] = b.astype(np.float32)
        arrays.update(extra)
        np.savez(path, **arrays)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | Path) -> QNetwork:
        """Read a network file written by `save`; PolicyError when it is not one."""
        where = Path(path)
        try:
            if where.stat().st_size > MAX_FILE_BYTES:
                raise PolicyError(f"{where}: larger than {MAX_FILE_BYTES} bytes, not a Q-network")
            with np.load(where, allow_pickle=False) as data:
                if "format" not in data.files or str(data["format"]) != FORMAT:
                    raise PolicyError(f"{where}: not an {FORMAT} Q-network file")
                layers = sum(1 for name in data.files if name.startswith("w"))
                weights = tuple(np.asarray(data[f"w{i}"], np.float32) for i in range(layers))
                biases = tuple(np.asarray(data[f"b{i}"], np.float32) for i in range(layers))
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
            raise PolicyError(f"cannot read the Q-network {where}: {err}") from None
        return cls(weights, biases)

    @classmethod
    def from_sb3(cls, model: Any) -> QNetwork:
        """The Q-network of a Stable-Baselines3 DQN with an ``MlpPolicy`` (its ``q_net``),
        copied to numpy; PolicyError for any other architecture."""
        layers = list(model.q_net.q_net)
        linear = [m for m in layers if type(m).__name__ == "Linear"]
        others = {type(m).__name__ for m in layers} - {"Linear", "ReLU"}
        extractor = type(model.q_net.features_extractor).__name__
        if others or extractor != "FlattenExtractor" or not linear:
            raise PolicyError(
                "only MlpPolicy DQNs with ReLU activations export to numpy, found "
                f"{extractor} and {sorted(others) or 'no linear layer'}"
            )
        weights = tuple(m.weight.detach().cpu().numpy().astype(np.float32) for m in linear)
        biases = tuple(m.bias.detach().cpu().numpy().astype(np.float32) for m in linear)
        return cls(weights, biases)


@functools.cache
def shipped_network() -> QNetwork:
    """The Q-network shipped with rtaa (``rtaa/sim/data/dqn.npz``), read once."""
    resource = importlib.resources.files("rtaa.sim") / "data" / SHIPPED
    with importlib.resources.as_file(resource) as path:
        if not path.exists():
            raise PolicyError(
                f"no trained DQN is shipped with this rtaa (rtaa/sim/data/{SHIPPED}); train one "
                "with bench/train_dqn.py (needs rtaa[learn]), or drive with --policy PATH --trust"
            )
        return QNetwork.load(path)


def _check_fits(network_inputs: int, network_actions: int, observer: PilotObservation) -> None:
    if network_inputs != observer.size or network_actions != len(PILOT_ACTIONS):
        raise PolicyError(
            f"the policy maps {network_inputs} inputs to {network_actions} actions; the pilot's "
            f"spaces have {observer.size} observations and {len(PILOT_ACTIONS)} actions"
        )


class DqnPlanner:
    """The shipped DQN pilot (or any `QNetwork`) as a planner: observation → greedy action →
    `Command`. Stateless between decisions."""

    def __init__(self, mission: Mission, network: QNetwork | None = None) -> None:
        self.mission = mission
        self.network = network if network is not None else shipped_network()
        self.observer = PilotObservation(mission)
        _check_fits(self.network.inputs, self.network.actions, self.observer)

    def reset(self) -> None:
        """Nothing to forget: the policy is a function of the observation."""

    def plan(self, state: WorldState | np.ndarray) -> Command:
        """The command of the greedy action in `state` (a `WorldState`; the pilot's own
        observation cannot be turned back into one, so arrays are refused)."""
        if isinstance(state, np.ndarray):
            raise TypeError("DqnPlanner plans from a WorldState, not an observation vector")
        action = self.network.act(self.observer.encode(state))
        return action_command(int(action), state, self.mission)


class Sb3Planner:
    """A user's Stable-Baselines3 model (trained on the pilot's spaces) as a planner.

    Loading unpickles code from the file: pass ``trust=True`` only for a file you
    made or trust. `algorithm` names the SB3 class that saved it (``"DQN"``,
    ``"PPO"``, …).
    """

    def __init__(
        self, mission: Mission, path: str | Path, *, trust: bool = False, algorithm: str = "DQN"
    ) -> None:
        if not trust:
            raise PolicyError(
                f"{path}: a Stable-Baselines3 file unpickles code when loaded; "
                "load it only with trust=True (rtaa run --trust)"
            )
        try:
            import stable_baselines3
        except ImportError:
            raise PolicyError(
                "loading a Stable-Baselines3 policy needs the optional extra: "
                "pip install 'rtaa[learn]'"
            ) from None
        cls = getattr(stable_baselines3, algorithm, None)
        if cls is None:
            raise PolicyError(f"Stable-Baselines3 has no algorithm named {algorithm!r}")
        if not Path(path).is_file():
            raise PolicyError(f"{path}: no such policy file")
        try:
            self.model = cls.load(str(path), device="cpu")
        except Exception as err:  # whatever unpickling a foreign file raises
            raise PolicyError(f"cannot load {path} as an SB3 {algorithm}: {err}") from None
        self.mission = mission
        self.observer = PilotObservation(mission)
        space = self.model.observation_space
        actions = getattr(self.model.action_space, "n", -1)
        _check_fits(int(np.prod(space.shape or (0,))), int(actions), self.observer)

    def reset(self) -> None:
        """Nothing to forget (a recurrent policy's state is not supported)."""

    def plan(self, state: WorldState | np.ndarray) -> Command:
        """The command of the model's deterministic action in `state`."""
        if isinstance(state, np.ndarray):
            raise TypeError("Sb3Planner plans from a WorldState, not an observation vector")
        action, _ = self.model.predict(self.observer.encode(state), deterministic=True)
        return action_command(int(action), state, self.mission)
