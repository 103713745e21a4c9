"""A Python block (see :mod:`pysim.cosim.blocks`) as a :mod:`pysim.cosim.component`.

Why an adapter rather than making every controller implement the full component protocol: the
block protocol (``inputs``, ``outputs``, ``reset``, ``step``) is what a control engineer writes
and tests on its own; the adapter adds the life cycle, so the master meets one protocol only.
A block has direct feedthrough: ``write_inputs(t)`` gathers its inputs from the signal vector,
``read_outputs(t)`` evaluates ``step(t, u, y)`` with ``y`` a view of the signal vector.  The
first evaluation after ``setup`` calls ``reset(t0, u)`` first (the master's tick-0 semantics).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from pysim.cosim.component import ComponentBase, Variable
from pysim.cosim.errors import BlockError


def block_interface(inputs: Sequence[str], outputs: Sequence[str], units: Mapping[str, str]) -> dict[str, Variable]:
    """Block ports as component variables (all Real)."""
    out = {p: Variable(p, "Real", "input", unit=units.get(p) or None) for p in inputs}
    out.update({p: Variable(p, "Real", "output", unit=units.get(p) or None) for p in outputs})
    return out


class BlockComponent(ComponentBase):
    """Wraps one block instance built by ``factory()`` (called at instantiate and at reset)."""

    direct_feedthrough = True

    def __init__(self, name: str, factory: Callable[[], Any], inputs: Sequence[str], outputs: Sequence[str],
                 units: Mapping[str, str]) -> None:
        self.name = name
        self.factory = factory
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self.variables = block_interface(self.inputs, self.outputs, units)
        self.block: Any = None
        self.log: list[str] = []
        self._reset_pending = True

    def instantiate(self) -> None:
        block = self.factory()
        if tuple(block.inputs) != self.inputs or tuple(block.outputs) != self.outputs:
            raise RuntimeError(
                f"block '{self.name}' changed its ports between load and run "
                f"({self.inputs}->{self.outputs} vs {tuple(block.inputs)}->{tuple(block.outputs)}); "
                "ports may depend on parameters, not on the plant's parameter values")
        self.block = block
        self._reset_pending = True

    def setup(self, start_time: float, stop_time: float, values: Mapping[str, Any]) -> None:
        self._reset_pending = True

    def get(self, names: Sequence[str]) -> list[Any]:
        idx = {p: i for i, p in enumerate(self.outputs)}
        return [float(self._y[idx[n]]) for n in names]

    def set(self, values: Mapping[str, Any]) -> None:
        raise NotImplementedError("a block's values are its constructor parameters and constant inputs")

    def bind(self, signals: np.ndarray, outputs: Sequence[str], out_start: int,
             inputs: Sequence[str], in_slots: Sequence[int]) -> None:
        if tuple(outputs) != self.outputs or tuple(inputs) != self.inputs:
            raise ValueError(f"block '{self.name}': bind all ports in declaration order")
        self._y = signals[out_start:out_start + len(outputs)]
        self._out_start = out_start
        self._u = np.zeros(len(inputs))
        self._idx = np.array(in_slots, dtype=np.intp)
        take, u, idx, y, name = signals.take, self._u, self._idx, self._y, self.name
        step = self._step = self.block.step  # the one both loops call (a step replaced later is not seen)

        def write_inputs(t: float) -> None:
            take(idx, None, u, "clip")  # mode "clip": ~5x cheaper than np.take(out=) (measured)

        def read_outputs(t: float) -> None:
            try:
                step(t, u, y)
            except Exception as exc:
                raise BlockError(name, t, exc) from exc

        self._evaluate = read_outputs
        self.write_inputs = write_inputs
        self.read_outputs = self._first_evaluation

    def native_block(self) -> tuple[Callable[..., Any], np.ndarray, np.ndarray, np.ndarray]:
        """(the block's own ``step``, its input buffer, its output view, the signal slots the input
        gathers), after bind and the first evaluation: the native core (:mod:`pysim.cosim.native`)
        gathers and calls these itself, and a failure is turned into a :class:`BlockError` by
        its caller, as :meth:`read_outputs` would."""
        return self._step, self._u, self._y, self._idx

    def native_step(self) -> Any:
        """The block's C step (a :class:`pysim.cosim.native_block.NativeStep`) if it offers one
        after its reset, else None: the native core then calls it instead of :meth:`step`."""
        offer = getattr(self.block, "native_step", None)
        return offer() if callable(offer) else None

    def _first_evaluation(self, t: float) -> None:
        try:
            self.block.reset(t, self._u)
        except Exception as exc:
            raise BlockError(self.name, t, exc) from exc
        self._evaluate(t)
        self.read_outputs = self._evaluate

    def exit_initialization(self) -> None:
        pass

    def do_step(self, t: float, h: float) -> None:
        pass

    def write_inputs(self, t: float) -> None:  # replaced in bind
        raise RuntimeError("bind() first")

    def read_outputs(self, t: float) -> None:  # replaced in bind
        raise RuntimeError("bind() first")

    def events(self) -> list[dict]:
        fn = getattr(self.block, "events", None)
        return list(fn() or []) if callable(fn) else []

    def close(self) -> None:
        pass
