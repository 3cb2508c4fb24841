"""The thin call path (`rtaa.model.direct`): the library's own extension calls the
generated entry point on bound buffers and computes exactly what CasADi's call of
the same library computes; it refuses buffers that do not fit."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtaa.model.codegen import compile_library
from rtaa.model.direct import python_include
from rtaa.monitor.successor import SuccessorSafeMonitor
from rtaa.spec.compile import load_mission
from rtaa.testing.monitor import commands, monitor_inputs

SPECS = Path(__file__).resolve().parents[1] / "specs"
MISSION = load_mission(SPECS / "adjacent_early.mission")

pytestmark = pytest.mark.skipif(
    python_include() is None or not sys.platform.startswith("linux"),
    reason="the thin call path is built on Linux with the interpreter's Python.h",
)


def _toy() -> ca.Function:
    x, y = ca.SX.sym("x", 2), ca.SX.sym("y", 3, 2)
    return ca.Function("direct_toy", [x, y], [ca.vertcat(ca.sin(x[0]) * x[1], ca.fmax(x[0], x[1])),
                                              ca.sum2(y), ca.sum1(ca.sum2(y))])


def test_bound_returns_the_outputs_asked_for_and_writes_every_output():
    library = compile_library(_toy())
    assert library.entry is not None
    x, y = np.array([0.3, -2.0]), np.arange(6.0).reshape(2, 3)  # CasADi's 3×2, column-major
    first, second, third = np.zeros(2), np.zeros(3), np.zeros(1)
    bound = library.entry.Bound((x, y), (first, second, third), (2, 0))
    returned = bound.evaluate()
    expected = [np.array(v).ravel() for v in library.function(x, y.T)]
    np.testing.assert_array_equal(first, expected[0])
    np.testing.assert_array_equal(second, expected[1])
    assert returned == (*expected[2], *expected[0])
    x[0] = math.nan  # the buffers are read at every call
    assert math.isnan(bound.evaluate()[1])
    bound.put(0, (0.5,))  # from the start of the input: the rest stays
    np.testing.assert_array_equal(x, [0.5, -2.0])
    bound.put(1, (1, 2.0, np.float64(3.0)))
    np.testing.assert_array_equal(y.ravel(), [1.0, 2.0, 3.0, 3.0, 4.0, 5.0])


@pytest.mark.parametrize("args, error", [
    ((0, (1.0, 2.0, 3.0)), ValueError), ((2, (1.0,)), ValueError), ((0, [1.0]), TypeError),
    ((0, ("a",)), TypeError), ((0,), TypeError),
], ids=["too many", "no such input", "not a tuple", "not a number", "no values"])
def test_put_refuses_what_does_not_fit(args, error):
    library = compile_library(_toy())
    assert library.entry is not None
    bound = library.entry.Bound((np.zeros(2), np.zeros(6)), (np.zeros(2), np.zeros(3),
                                                              np.zeros(1)), ())
    with pytest.raises(error):
        bound.put(*args)


@pytest.mark.parametrize("inputs, outputs, returned, error", [
    ((np.zeros(2), np.zeros(5)), (np.zeros(2), np.zeros(3), np.zeros(1)), (), ValueError),
    ((np.zeros(2), np.zeros(6, dtype=np.float32)), (np.zeros(2), np.zeros(3), np.zeros(1)), (),
     TypeError),
    ((np.zeros(2), np.zeros(12)[::2]), (np.zeros(2), np.zeros(3), np.zeros(1)), (), ValueError),
    ((np.zeros(2), np.zeros(6)), (np.zeros(2), np.zeros(3)), (), ValueError),
    ((np.zeros(2), np.zeros(6)), (np.zeros(2), np.zeros(3), np.zeros(1)), (3,), ValueError),
    ((np.zeros(2), np.zeros(6)), (np.zeros(2), np.zeros(3), np.zeros(1).tobytes()), (),
     BufferError),
], ids=["too short", "float32", "strided", "an output missing", "no such output", "read-only"])
def test_bound_refuses_buffers_that_do_not_fit(inputs, outputs, returned, error):
    library = compile_library(_toy())
    assert library.entry is not None
    with pytest.raises(error):
        library.entry.Bound(inputs, outputs, returned)


def _toy_bound(**table):
    library = compile_library(_toy())
    assert library.entry is not None
    x, y = np.zeros(2), np.zeros((2, 3))  # y: CasADi's 3×2, two rows of three slots
    outputs = (np.zeros(2), np.zeros(3), np.zeros(1))
    return library, x, y, library.entry.Bound((x, y), outputs, (2,), **table)


def test_call_puts_the_head_writes_the_table_fills_the_rest_and_evaluates():
    library, x, y, bound = _toy_bound(head=0, table=1, fill=(7.0, -1.0))
    returned = bound.call((0.5, 2.0), np.array([[1.0, 2.0], [3.0, 4.0]]))
    np.testing.assert_array_equal(x, [0.5, 2.0])
    np.testing.assert_array_equal(y, [[1.0, 2.0, 7.0], [3.0, 4.0, -1.0]])
    assert returned == tuple(np.array(library.function(x, y.T)[2]).ravel())
    bound.call((0.5, 2.0), np.zeros((2, 0)))  # no vehicles: every slot filled
    np.testing.assert_array_equal(y, [[7.0] * 3, [-1.0] * 3])
    bound.call((0.5, 2.0), np.ones((2, 3)))  # a full table: no fill
    np.testing.assert_array_equal(y, np.ones((2, 3)))


@pytest.mark.parametrize("head, table, error", [
    ((1.0, 2.0), np.zeros((3, 1)), TypeError), ((1.0, 2.0), np.zeros((2, 4)), ValueError),
    ((1.0, 2.0), np.zeros((2, 2), dtype=np.float32), TypeError),
    ((1.0, 2.0), np.zeros((2, 4))[:, ::2], ValueError), ((1.0, 2.0), np.zeros(2), TypeError),
    ([1.0, 2.0], np.zeros((2, 1)), TypeError), ((1.0, 2.0, 3.0), np.zeros((2, 1)), ValueError),
], ids=["rows", "too many columns", "float32", "strided", "one-dimensional", "head not a tuple",
        "head too long"])
def test_call_refuses_a_head_or_table_that_does_not_fit(head, table, error):
    _, _, _, bound = _toy_bound(head=0, table=1, fill=(0.0, 0.0))
    with pytest.raises(error):
        bound.call(head, table)


def test_call_needs_a_bound_made_with_a_head_and_a_table_that_fits_its_fill():
    _, _, _, bound = _toy_bound()
    with pytest.raises(TypeError):
        bound.call((1.0, 2.0), np.zeros((2, 1)))
    with pytest.raises(ValueError):  # 6 numbers are not rows of 4
        _toy_bound(head=0, table=1, fill=(0.0,) * 4)
    with pytest.raises(ValueError):  # a table without a fill
        _toy_bound(head=0, table=1)


_monitor = SuccessorSafeMonitor(MISSION, horizon=4)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_kernel_through_its_extension_computes_what_casadis_call_computes(data):
    kernel = _monitor.kernel
    assert kernel._bound is not None  # the monitor runs the thin path
    inp, u = data.draw(monitor_inputs(MISSION)), data.draw(commands(MISSION))
    if len(inp.others) > kernel.slots:
        return
    state = _monitor.admissibility.state_of(inp)
    decided = kernel.decide(inp, u.target_lane, u.target_speed, state)  # the one-call path
    kernel.load(inp, u.target_lane, u.target_speed, state)
    returned = kernel.run()
    assert repr(decided) == repr(returned)  # NaN included
    # The buffers are CasADi's matrices column-major: (H·F, 2) is 2×HF, (5, slots) slots×5.
    inputs = [kernel._head, kernel._commands.T, kernel._others.T, kernel._params]
    via_casadi = [np.array(v).ravel(order="F") for v in kernel.function(*inputs)]
    for found, expected in zip(
        [kernel.frames, kernel.steps, kernel.events, kernel.summary, kernel.mission_summary],
        via_casadi, strict=True,
    ):
        assert found is not None
        np.testing.assert_array_equal(found.ravel(), expected)
    assert returned == (*via_casadi[3], *via_casadi[4])
