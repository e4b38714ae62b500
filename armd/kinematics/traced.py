"""Float arithmetic traced once into straight-line Python: the walk of one configuration, written out.

For one configuration the interpreter's cost of a loop over the joints (its steps unpacked, its
kinds compared, the products of zero entries taken) is several times that of the arithmetic left.
Running the same code once on ``Traced`` values records each operation as one assignment of the
generated function, in the order the floats would have been computed, with the constants in the
source. Operations on constants are folded as they run; a product with a constant 0.0 is 0.0 and
a sum with it, or a product with 1.0, is the other operand. Every value then is the float walk's
(a ±0 term changes no sum but a zero's sign), except that a NaN or an infinity, which a zero
factor would have spread, is not: a traced function is for finite inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

Value = Any  # a float or a Traced


class Tape:
    """The assignments of one trace, in order."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def record(self, expression: str) -> Traced:
        """A new value computed by ``expression``."""
        name = f"t{len(self.lines)}"
        self.lines.append(f"    {name} = {expression}")
        return Traced(self, name)


def _source(value: Value) -> str:
    """A value's name in the generated source, or a constant's exact literal."""
    return value.name if isinstance(value, Traced) else repr(float(value))


class Traced:
    """A float of the traced function: the name it is held under there."""

    __slots__ = ("name", "tape")

    def __init__(self, tape: Tape, name: str) -> None:
        self.tape, self.name = tape, name

    def __add__(self, other: Value) -> Value:
        if not isinstance(other, Traced) and other == 0.0:
            return self
        return self.tape.record(f"{self.name} + {_source(other)}")

    def __radd__(self, other: Value) -> Value:
        return self if other == 0.0 else self.tape.record(f"{_source(other)} + {self.name}")

    def __sub__(self, other: Value) -> Value:
        if not isinstance(other, Traced) and other == 0.0:
            return self
        return self.tape.record(f"{self.name} - {_source(other)}")

    def __rsub__(self, other: Value) -> Value:
        return self.tape.record(f"{_source(other)} - {self.name}")

    def __mul__(self, other: Value) -> Value:
        if not isinstance(other, Traced) and other in (0.0, 1.0):
            return self if other == 1.0 else 0.0
        return self.tape.record(f"{self.name} * {_source(other)}")

    def __rmul__(self, other: Value) -> Value:
        if other in (0.0, 1.0):
            return self if other == 1.0 else 0.0
        return self.tape.record(f"{_source(other)} * {self.name}")


def written_out(walk: Callable[[list[Value], Callable, Callable], list[tuple[Value, ...]]], count: int) -> Callable:
    """``walk(values, sin, cos)`` (a list of tuples of floats from ``count`` floats) as one straight-line
    function of a list of ``count`` finite floats."""
    tape = Tape()
    names = [Traced(tape, f"q{k}") for k in range(count)]

    def traced_call(function: str) -> Callable[[Value], Value]:
        return lambda value: tape.record(f"{function}({_source(value)})")

    out = walk(names, traced_call("sin"), traced_call("cos"))
    rows = ", ".join(f"({', '.join(_source(v) for v in row)},)" for row in out)
    lines = ["def walk(q):", f"    {', '.join(v.name for v in names)}, = q", *tape.lines, f"    return [{rows}]"]
    namespace: dict = {"sin": math.sin, "cos": math.cos, "inf": math.inf, "nan": math.nan}  # (repr's names for those)
    exec(compile("\n".join(lines), "<traced walk>", "exec"), namespace)  # the source is built above from floats
    return namespace["walk"]
