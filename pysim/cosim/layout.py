"""Where every signal of a run lives: the one data layout that every loop of the master reads.

Why a plain record: the Python loop, the native core and the stepwise API all need the same
facts (which slot of the signal vector holds which output, which slots a delayed connection
copies, which slots a trace row gathers).  When they were the master's private attributes, the
native loop reached into the master to read them; now the master computes a :class:`Layout`
once per run and hands it to whichever schedule runs the ticks.

The signal vector ``s`` holds, in this order: the outputs each stepped component reports (Real,
then Integer, then Boolean, per component, in file order), the block outputs (in evaluation
order), one slot per delayed source (its value at t_{k-1}), and the constant block inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pysim.cosim.component import order_by_type
from pysim.cosim.spec import Endpoint, SystemDescription


@dataclass
class Layout:
    """Slots of one run (see module docstring); ``s`` is the signal vector itself."""

    s: np.ndarray
    slot: dict[tuple[str, str], int]  # an output (stepped or block) -> its slot
    constants: dict[tuple[str, str], int]  # a block input given a constant -> its slot
    reads: dict[str, list[str]]  # component -> the outputs it reports, in slot order
    out_start: dict[str, int]  # component -> the slot of its first output
    inputs: dict[str, list[str]]  # component -> its driven inputs
    in_slots: dict[str, list[int]]  # component -> the slot each of those inputs reads
    delay_src: np.ndarray  # slots copied into s[delay_start:] before each tick's reads
    delay_start: int
    rec_idx: np.ndarray  # the slots of one trace row (after the time column)
    columns: list[str] = field(default_factory=list)

    def source_of(self, comp: str, var: str) -> int | None:
        """The slot a variable's value is in during a run: its own output slot, the constant it
        is given, or the slot its connection reads; None when the run never holds it."""
        key = (comp, var)
        if key in self.slot:
            return self.slot[key]
        if key in self.constants:
            return self.constants[key]
        if var in self.inputs.get(comp, ()):
            return self.in_slots[comp][self.inputs[comp].index(var)]
        return None


def plan(system: SystemDescription) -> Layout:
    """The layout of ``system`` (no component is touched)."""
    driven: dict[tuple[str, str], tuple[Endpoint, int]] = {
        (c.dst.component, c.dst.var): (c.src, c.delay) for c in system.connections}
    reads: dict[str, list[str]] = {name: [] for name in system.stepped}

    def want_read(comp: str, var: str) -> None:
        if var not in reads[comp]:
            reads[comp].append(var)

    for c in system.connections:
        if c.src.component in reads:
            want_read(c.src.component, c.src.var)
    for ep in system.recording:
        if ep.component in reads and (ep.component, ep.var) not in driven:
            want_read(ep.component, ep.var)

    slot: dict[tuple[str, str], int] = {}
    n = 0
    out_start: dict[str, int] = {}
    for name, names in reads.items():
        names[:] = order_by_type(system.components[name].variables, names)
        out_start[name] = n
        for var in names:
            slot[(name, var)] = n
            n += 1
    for name in system.order:
        out_start[name] = n
        for port in system.blocks[name].outputs:
            slot[(name, port)] = n
            n += 1
    reads.update({name: list(system.blocks[name].outputs) for name in system.order})
    delayed: dict[tuple[str, str], int] = {}
    delay_src: list[int] = []
    for c in system.connections:
        key = (c.src.component, c.src.var)
        if c.delay and key not in delayed:
            delayed[key] = n
            delay_src.append(slot[key])
            n += 1
    delay_start = n - len(delay_src)
    constants: dict[tuple[str, str], int] = {}
    const_values: list[float] = []
    for name in system.order:
        for port, value in system.blocks[name].constants.items():
            constants[(name, port)] = n
            const_values.append(value)
            n += 1

    s = np.zeros(n)
    if const_values:
        s[n - len(const_values):] = const_values

    def source_slot(comp: str, var: str) -> int:
        if (comp, var) in constants:
            return constants[(comp, var)]
        src, delay = driven[(comp, var)]
        key = (src.component, src.var)
        return delayed[key] if delay else slot[key]

    inputs: dict[str, list[str]] = {name: [v for (c, v) in driven if c == name] for name in system.stepped}
    inputs.update({name: list(system.blocks[name].inputs) for name in system.order})
    in_slots = {name: [source_slot(name, v) for v in names] for name, names in inputs.items()}
    rec = [slot[(ep.component, ep.var)] if (ep.component, ep.var) in slot else source_slot(ep.component, ep.var)
           for ep in system.recording]
    return Layout(s, slot, constants, reads, out_start, inputs, in_slots, np.array(delay_src, dtype=np.intp),
                  delay_start, np.array(rec, dtype=np.intp), ["time"] + [ep.label for ep in system.recording])
