"""Generated serial maps read a repeated input in place instead of from copies.

``f.map(name, "serial", n, reduce_in, [])`` gives an input that every one of
the n calls shares (the kernel's traffic table and parameters, for each of the
H·F frames). CasADi generates it as a wrapper that first copies the input n
times into the work array (``repmat``) and a loop that advances a pointer
through the copies. Each decision then writes and reads tens of KB of work
array that follow a period of simulation cold: for the kernel at H = 4 that is
most of the memory it touches. `read_in_place` rewrites the generated C so
that the loop's pointer stays on the input itself: the same numbers reach the
same calls, so the results are the same bits, without the copies.

The rewrite applies only where the generated text has exactly the shape
described (CasADi 3.8's codegen); any other text is left as generated.
"""

from __future__ import annotations

import re

__all__ = ["read_in_place"]

_SIGNATURE = ("(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, "
              "int mem) {\n")
_FUNCTION = re.compile(r"^static int (casadi_f\d+)" + re.escape(_SIGNATURE) + r"(.*?)^\}\n",
                       re.M | re.S)
# `@k = repmat(@j, n)`: n copies of `source` (size numbers each) into work `copies`.
_REPMAT = re.compile(
    r"  /\* #\d+: @\d+ = repmat\(@\d+, (?P<n>\d+)\) \*/\n"
    r"  for \(i=0;i<(?P=n);\+\+i\) \{\n"
    r"    casadi_copy\((?P<source>w\w+), (?P<size>\d+), (?P<copies>w\d+)\+ i\*(?P=size)\);\n"
    r"  \}\n"
)
# The call a wrapper makes with the copies.
_CALL = re.compile(r"  if \((casadi_f\d+)\(arg1, res1, iw, w, 0\)\) return 1;\n")
# A serial map's loop: n calls of the mapped Function, the argument pointers advanced.
_LOOP = re.compile(r"  for \(i=0; i<(\d+); \+\+i\) \{\n"
                   r"    if \(casadi_f\d+\(arg1, res1, iw, w, 0\)\) return 1;\n")


def _word(name: str) -> re.Pattern[str]:
    return re.compile(rf"\b{re.escape(name)}\b")


def read_in_place(text: str) -> str:
    """`text` with every serial map of a repeated input reading that input in place."""
    bodies = {m.group(1): m.group(2) for m in _FUNCTION.finditer(text)}
    for wrapper in list(bodies):
        body = new_body = bodies[wrapper]
        for repmat in _REPMAT.finditer(body):
            n, source, size, copies = (repmat.group(k) for k in ("n", "source", "size", "copies"))
            # The copies serve one argument of one call and nothing else: their
            # declaration, the copy loop and that argument.
            if len(_word(copies).findall(body)) != 3:
                continue
            argument = re.search(rf"  arg1\[(\d+)\]={copies};\n", body)
            if argument is None:
                continue
            # The source still holds the input when the call reads it (the generated
            # code reuses its variables).
            if _word(source).search(body, repmat.end(), argument.start()):
                continue
            called = _CALL.search(body, argument.end())
            if called is None:
                continue
            mapped = called.group(1)
            stride = f"    if (arg1[{argument.group(1)}]) arg1[{argument.group(1)}]+={size};\n"
            map_body = bodies.get(mapped, "")
            # A serial map of n calls, called from this wrapper alone.
            loop = _LOOP.search(map_body)
            if loop is None or loop.group(1) != n or map_body.count(stride) != 1:
                continue
            if len(re.findall(rf"\b{mapped}\(", text)) != 2:
                continue
            new_body = new_body.replace(repmat.group(0), "", 1).replace(
                argument.group(0), f"  arg1[{argument.group(1)}]={source};\n", 1)
            bodies[mapped] = map_body.replace(stride, "", 1)
        if new_body != body:
            bodies[wrapper] = new_body
    return _FUNCTION.sub(lambda m: f"static int {m.group(1)}{_SIGNATURE}{bodies[m.group(1)]}}}\n",
                         text)
