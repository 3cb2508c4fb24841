"""Evaluating a CasADi Function on preallocated buffers: `bind_buffers`, and
`SuccessorPredictor`, the vehicle model's successors of N candidate commands.

Calling a `casadi.Function` with numpy arguments converts every argument and
result (about 50–120 µs per call here). `Function.buffer()` instead binds the
function's inputs and outputs once to memory we own; each evaluation then
only runs the function. CasADi reads the memory column-major, so a C-ordered
numpy array of shape (N, 2) is CasADi's 2×N matrix with candidate n in column n.

The monitor's hot path is not `SuccessorPredictor` but its own kernel
(`rtaa.monitor.kernel.AdmissibilityKernel`: prediction and S_p check in one call),
which binds its buffers with `bind_buffers`; `SuccessorPredictor` predicts
successors alone (``bench/model_eval.py`` times it).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from rtaa.model.bicycle import STATE_SIZE
from rtaa.model.vehicle import COMMAND_SIZE, VehicleModel

__all__ = ["SuccessorPredictor", "bind_buffers"]


class SuccessorPredictor:
    """Predicts x̂_{t+1..t+H} for N candidate commands, each held over the horizon.

    Build one per (horizon, candidates) and reuse it; `predict` allocates
    nothing. The array it returns is the predictor's own output buffer,
    overwritten by the next call: copy it to keep it.
    """

    def __init__(
        self, model: VehicleModel, horizon: int, candidates: int = 1, jit: bool = False
    ) -> None:
        self.horizon = horizon
        """Successors predicted per candidate, H."""
        self.candidates = candidates
        """Commands judged per call, N."""
        self.function = model.successors(horizon, candidates, jit)
        """The `casadi.Function` evaluated (see `VehicleModel.successors`)."""
        self._state = np.zeros(STATE_SIZE)
        self._commands = np.zeros((candidates, COMMAND_SIZE))
        self._successors = np.zeros((candidates * horizon, STATE_SIZE))
        self._view = self._successors.reshape(candidates, horizon, STATE_SIZE)
        # The buffer keeps raw pointers into these arrays: they live as long as self.
        self._buffer, self._evaluate = bind_buffers(
            self.function, (self._state, self._commands), (self._successors,)
        )

    def predict(
        self, state: npt.ArrayLike, commands: npt.ArrayLike
    ) -> npt.NDArray[np.float64]:
        """Successors, shape (N, H, 5): [n, k] is the state after period k+1 under command n.

        `state` is (x, y, heading, speed, fuel used); `commands` has shape (N, 2)
        (or (2,) when N = 1), rows (target_lane, target_speed).
        """
        self._state[:] = state
        self._commands[:] = commands
        self._evaluate()
        return self._view


def bind_buffers(
    function: Any, inputs: tuple[np.ndarray, ...], outputs: tuple[np.ndarray, ...]
) -> tuple[Any, Any]:
    """`function.buffer()` with input i read from `inputs[i]` and output i written to
    `outputs[i]`, by memory: (buffer, evaluate), where ``evaluate()`` runs the function.

    The buffer keeps raw pointers into the arrays: keep them (and the buffer)
    alive as long as `evaluate` is called. The binding rejects arrays that are
    too small or not contiguous.
    """
    buffer, evaluate = function.buffer()
    # casadi's type stub lists a byte-size argument that the Python binding
    # takes from the memoryview itself.
    for i, array in enumerate(inputs):
        buffer.set_arg(i, memoryview(array))  # type: ignore[arg-type]
    for i, array in enumerate(outputs):
        buffer.set_res(i, memoryview(array))  # type: ignore[arg-type]
    return buffer, evaluate
