"""The ticks of a run, behind one interface: ``advance(k0, k1)`` runs ticks k0..k1.

Why one interface: the master (and through it the stepwise API) must not care whether the ticks
run in Python or in the native core; it decides which ticks run, when the trace is flushed and
what time it is, and a schedule only does the work of the ticks it is given.  Two schedules:

* :class:`PythonSchedule` (here): the reference, every component through its protocol methods;
  it runs every system, Python stepped components (a HIL bench) and FMUs the core cannot call
  (FMI 1.0, Model Exchange) included;
* :class:`pysim.cosim.native.NativeSchedule`: the same calls in the same order from C, for systems
  whose stepped components all declare ``native = True``.

Both give the same trace bit for bit (tests/test_native.py, tests/test_schedules.py).  A
schedule keeps ``ticks`` (ticks completed) and ``rows`` (trace rows recorded) current as it
goes, so that after a failure in the middle of a stretch the master knows how far it got.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pysim.cosim.feedthrough import TickPlan
from pysim.cosim.layout import Layout
from pysim.cosim.trace_buffer import TraceBuffer


class PythonSchedule:
    """The reference loop (the order of work in a tick: :mod:`pysim.cosim.feedthrough`)."""

    def __init__(self, layout: Layout, plan: TickPlan, stepped: Mapping[str, Any], blocks: Mapping[str, Any],
                 h: float, n_ticks: int) -> None:
        self.layout, self.h, self.n_ticks = layout, h, n_ticks
        self.plan, self.stepped, self.blocks = plan, stepped, blocks
        self.ticks = 0
        self.rows = 1  # row 0 is recorded by the master's initialization

    def advance(self, k0: int, k1: int, buffer: TraceBuffer) -> None:
        """Ticks k0..k1; their rows must lie in ``buffer.current`` (the master stops a stretch at a
        chunk's last row).  Locals are bound up front: attribute lookups dominate at this scale."""
        layout, plan = self.layout, self.plan
        h, n_ticks = self.h, self.n_ticks
        s = layout.s
        take = s.take  # bound method with mode "clip": ~5x cheaper than np.take(..., out=) (measured)
        steppers = [c.do_step for c in self.stepped.values()]
        readers = [self.stepped[name].read_outputs for name in plan.early_reads]
        ordered = []  # the topological part: gather/evaluate a block, set/read a stepped component
        for kind, name in plan.late:
            comp = self.blocks[name] if kind == "block" else self.stepped[name]
            ordered += [comp.write_inputs, comp.read_outputs]
        writers = [self.stepped[name].write_inputs for name in plan.final_writes]
        rec_idx, delay_src = layout.rec_idx, layout.delay_src
        d0, d1 = layout.delay_start, layout.delay_start + len(delay_src)
        has_delays = d1 > d0
        rec, row0 = buffer.current[:, 1:], buffer.row0
        t_prev = (k0 - 1) * h
        for k in range(k0, k1 + 1):
            t = k * h
            dt = t - t_prev
            for do_step in steppers:
                do_step(t_prev, dt)
            self.ticks = k
            if has_delays:
                s[d0:d1] = s[delay_src]
            for read in readers:
                read(t)
            for call in ordered:
                call(t)
            take(rec_idx, None, rec[k - row0], "clip")
            self.rows = k + 1
            if k < n_ticks:
                for write in writers:
                    write(t)
            t_prev = t
