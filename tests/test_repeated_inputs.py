"""Serial maps read a repeated input in place (`rtaa.model.repeated_inputs`): the copies go,
the compiled results stay those of CasADi's virtual machine, and an input whose variable
the generated code reuses before the call keeps its copies."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from rtaa.model.codegen import compile_function
from rtaa.model.repeated_inputs import read_in_place


def _mapped(name: str, repeated: list[int]) -> ca.Function:
    """A map over 7 columns of x of a Function of (x[2], p[3], q[3])."""
    x, p, q = ca.SX.sym("x", 2), ca.SX.sym("p", 3), ca.SX.sym("q", 3)
    f = ca.Function("f", [x, p, q], [ca.vertcat(x[0] * p[0] + q[1], ca.sin(x[1]) - p[2] * q[0])])
    columns = [ca.MX.sym("X", 2, 7), ca.MX.sym("P", 3, 7), ca.MX.sym("Q", 3, 7)]
    inputs = [ca.MX.sym(c.name(), c.size1(), 1) if i in repeated else c
              for i, c in enumerate(columns)]
    mapped = f.map("m", "serial", 7, repeated, [])
    return ca.Function(name, inputs, [mapped(*inputs)])


def _generated(function: ca.Function, tmp_path) -> str:
    generator = ca.CodeGenerator(f"{function.name()}.c")
    generator.add(function)
    with open(generator.generate(str(tmp_path) + "/")) as f:
        return f.read()


def _same_as_the_virtual_machine(function: ca.Function) -> None:
    built = compile_function(function)
    rng = np.random.default_rng(7)
    for _ in range(5):
        args = [rng.normal(size=function.size_in(i)) for i in range(function.n_in())]
        args[0][0, 0] = math.nan  # a NaN propagates alike
        for found, expected in zip(built.call(args), function.call(args), strict=True):
            np.testing.assert_array_equal(np.array(found), np.array(expected))


def test_a_repeated_input_is_no_longer_copied_and_the_results_are_the_same(tmp_path):
    function = _mapped("repeated_one", [1])
    text = _generated(function, tmp_path)
    assert text.count("repmat") == 1
    assert read_in_place(text).count("repmat") == 0
    _same_as_the_virtual_machine(function)


def test_an_input_whose_variable_is_reused_before_the_call_keeps_its_copies(tmp_path):
    function = _mapped("repeated_two", [1, 2])
    text = _generated(function, tmp_path)
    # CasADi copies both inputs through one work variable: only the second copy goes.
    assert text.count("repmat") == 2
    assert read_in_place(text).count("repmat") == 1
    _same_as_the_virtual_machine(function)


def test_text_of_another_shape_is_left_as_generated(tmp_path):
    function = _mapped("repeated_none", [])
    text = _generated(function, tmp_path)
    assert read_in_place(text) == text
    assert read_in_place("int main(void) { return 0; }\n") == "int main(void) { return 0; }\n"
