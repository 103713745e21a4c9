"""Direct feedthrough: which outputs depend on which inputs at the same instant, the order of
work inside a tick that follows from it, and the algebraic loops it refuses.

Why: an output that depends directly on an input (a washout filter's ``(q - x)/T``, a PID's
proportional term) is only ``y(x_k, u_k)`` if it is read after that input is set at t_k.  A
master that reads every output right after ``doStep`` and never again records it with the
previous tick's input, and passes it on so: every feedthrough link then adds a tick of delay
that the real system does not have (issue 17; Ecos, OMSimulator and libcosim order by it).

Where the dependencies come from:

* an FMU: its ModelStructure (FMI 2.0 ``Outputs/Unknown dependencies``, FMI 3.0 ``Output
  dependencies``); an output without the attribute depends on every input, as the standard
  says, and FMI 1.0 (no ModelStructure) likewise.  The system file can say what such an FMU
  leaves unsaid: ``feedthrough = { x = [] }`` in its component table (output -> the inputs it
  depends on) overrides the outputs it lists;
* a block: its class attribute ``feedthrough = {"output": ("input", ...), ...}``; an output it
  does not list, or a block without the attribute, depends on every input (a block's ``step``
  computes its outputs from its inputs);
* a Python component: ``direct_feedthrough`` (False: no output depends on an input; True:
  every output on every input), or a ``feedthrough`` mapping as a block's.

The tick (see the master's module docstring): every stepped component is stepped, the delayed
slots take their sources' values at t_{k-1}, the stepped components' outputs are read (the
early reads); then, in topological order, each block is evaluated and each stepped component
with a feedthrough output has its inputs set and its outputs read again; the trace row is
recorded; the stepped components' inputs are set for the next step (the final writes; skipped
for one whose inputs were all final when they were set in the order).  A cycle of same-instant
dependencies is an algebraic loop, refused at load naming it; ``delay = 1`` on one of its
connections cuts it.
"""

from __future__ import annotations

import heapq
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pysim.cosim.spec import BlockSpec, ClassSpec, Connection, FMUSpec, SystemDescription

Node = tuple[str, str]  # ("block", name) | ("stepped", name): a step of the topological part of a tick


def _inputs_and_outputs(spec: Any) -> tuple[list[str], list[str]]:
    if isinstance(spec, BlockSpec):
        return list(spec.inputs), list(spec.outputs)
    return ([v.name for v in spec.variables.values() if v.causality == "input"],
            [v.name for v in spec.variables.values() if v.causality == "output"])


def _declared(spec: Any, table: Mapping[str, Any], inputs: list[str], outputs: list[str]) -> dict[str, tuple[str, ...]]:
    out = {o: tuple(inputs) for o in outputs}
    for o, deps in table.items():
        if o in out:
            out[o] = tuple(d for d in deps if d in inputs)
    return out


def _elements(spec: Any, name: str) -> list[str]:
    """The component's variables for one FMI variable: itself, or its array elements ``name[i]``."""
    return [v for v in spec.variables if v == name or v.startswith(name + "[")]


def dependencies(spec: Any) -> dict[str, tuple[str, ...]]:
    """For each output of ``spec`` (its own variable names), the inputs it depends on directly."""
    inputs, outputs = _inputs_and_outputs(spec)
    if isinstance(spec, BlockSpec):
        return _declared(spec, getattr(spec.cls, "feedthrough", None) or {}, inputs, outputs)
    if isinstance(spec, ClassSpec):
        table = getattr(spec.cls, "feedthrough", None)
        if table is not None:
            return _declared(spec, table, inputs, outputs)
        every = bool(getattr(spec.cls, "direct_feedthrough", False))
        return {o: tuple(inputs) if every else () for o in outputs}
    out = {o: tuple(inputs) for o in outputs}  # FMI 1.0, and outputs the ModelStructure leaves out
    md = spec.md if isinstance(spec, FMUSpec) else None
    for unknown in (md.outputs if md is not None else []):
        if unknown.dependencies is None:
            continue
        deps = [e for d in unknown.dependencies if d.causality == "input" for e in _elements(spec, d.name)]
        for element in _elements(spec, unknown.variable.name):
            if element in out:
                out[element] = tuple(deps)
    out.update(spec.feedthrough if isinstance(spec, FMUSpec) else {})
    return out


def declared_by_fmu(spec: Any, output: str) -> bool:
    """Does the FMU's ModelStructure (or the system file) say what ``output`` depends on?"""
    if not isinstance(spec, FMUSpec) or output in spec.feedthrough:
        return True
    md = spec.md
    return any(u.dependencies is not None and output in _elements(spec, u.variable.name) for u in md.outputs)


def from_table(spec: Any, table: Any) -> tuple[dict[str, tuple[str, ...]], list[str]]:
    """An FMU component's ``feedthrough = { output = [inputs] }`` (role names), checked, as its own names."""
    inputs, outputs = _inputs_and_outputs(spec)
    where = f"component '{spec.name}': feedthrough"
    if not isinstance(table, Mapping):
        return {}, [f"{where} must be a table output = [inputs it depends on], e.g. feedthrough = {{ x = [] }}; "
                    f"got {table!r}"]
    out: dict[str, tuple[str, ...]] = {}
    problems = []
    for role, deps in table.items():
        var = spec.resolve(role)
        if var not in outputs:
            problems.append(f"{where} names '{role}', which is not an output; outputs: "
                            f"{', '.join(spec.role_of(o) for o in outputs)}")
            continue
        if not isinstance(deps, list) or not all(isinstance(d, str) for d in deps):
            problems.append(f"{where} of '{role}' must be a list of input names, got {deps!r}")
            continue
        bad = [d for d in deps if spec.resolve(d) not in inputs]
        if bad:
            problems.append(f"{where} of '{role}' names {bad}, which are not inputs; inputs: "
                            f"{', '.join(spec.role_of(i) for i in inputs)}")
            continue
        out[var] = tuple(spec.resolve(d) for d in deps)
    return out, problems


@dataclass
class TickPlan:
    """The order of work inside a tick (see module docstring), by component name."""

    early_reads: list[str]  # stepped components read right after the step, file order
    late: list[Node]  # the topological part: blocks, and stepped components set then read again
    final_writes: list[str]  # stepped components whose inputs are set after the row, file order

    def describe(self) -> str:
        steps = [name if kind == "block" else f"{name} (inputs set, outputs read)" for kind, name in self.late]
        return " -> ".join(steps) if steps else "(nothing)"


def _graph(system: SystemDescription) -> tuple[dict[Node, set[Node]], dict[str, dict[str, tuple[str, ...]]],
                                               dict[str, set[str]]]:
    """Same-instant edges between the nodes of the topological part (node -> the nodes it needs),
    each component's dependencies, and each component's inputs that feed through."""
    deps = {name: dependencies(spec) for name, spec in system.components.items()}
    fed = {name: {i for ins in d.values() for i in ins} for name, d in deps.items()}  # inputs that feed through
    nodes: dict[Node, set[Node]] = {}
    for name in system.order:
        nodes[("block", name)] = set()
    for name in system.stepped:
        if fed[name]:
            nodes[("stepped", name)] = set()
    for c in system.connections:
        if c.delay:
            continue
        producer = _producer(system, deps, c)
        consumer = _consumer(system, fed, c)
        if producer is not None and consumer is not None:
            nodes[consumer].add(producer)
    return nodes, deps, fed


def _producer(system: SystemDescription, deps: dict[str, dict[str, tuple[str, ...]]], c: Connection) -> Node | None:
    if c.src.component in system.blocks:
        return ("block", c.src.component)
    return ("stepped", c.src.component) if deps[c.src.component].get(c.src.var) else None


def _consumer(system: SystemDescription, fed: dict[str, set[str]], c: Connection) -> Node | None:
    if c.dst.var not in fed[c.dst.component]:
        return None
    return ("block" if c.dst.component in system.blocks else "stepped", c.dst.component)


def declaration_problems(system: SystemDescription) -> list[str]:
    """A block's or a Python component's ``feedthrough`` that names ports it does not have."""
    problems = []
    for name, spec in system.components.items():
        table = getattr(spec.cls, "feedthrough", None) if isinstance(spec, (BlockSpec, ClassSpec)) else None
        if table is None:
            continue
        inputs, outputs = _inputs_and_outputs(spec)
        if not isinstance(table, Mapping):
            problems.append(f"component '{name}': feedthrough must map outputs to the inputs they depend on, "
                            f"e.g. {{\"{outputs[0] if outputs else 'y'}\": ()}}; got {table!r}")
            continue
        for out, deps in table.items():
            if out not in outputs:
                problems.append(f"component '{name}': feedthrough names output '{out}', which it does not have; "
                                f"outputs: {', '.join(outputs)}")
            for d in (deps if isinstance(deps, (list, tuple)) else [deps]):
                if d not in inputs:
                    problems.append(f"component '{name}': feedthrough of '{out}' names input '{d}', which it does "
                                    f"not have; inputs: {', '.join(inputs)}")
    return problems


def loop_problems(system: SystemDescription) -> list[str]:
    """Each algebraic loop, named by its connections, with the cut (empty: none)."""
    problems = declaration_problems(system)
    if problems:
        return problems
    nodes, deps, fed = _graph(system)
    cycle = _find_cycle(nodes)
    if cycle is None:
        return []
    first = min(range(len(cycle)), key=lambda i: list(system.components).index(cycle[i][1]))
    cycle = cycle[first:] + cycle[:first]  # named from the component first in the file
    links, assumed = [], []
    for a, b in zip(cycle, cycle[1:] + cycle[:1], strict=True):  # a feeds b
        for c in system.connections:
            if not c.delay and _producer(system, deps, c) == a and _consumer(system, fed, c) == b:
                links.append(f"{c.src.label} -> {c.dst.label}")
                if not declared_by_fmu(system.components[c.src.component], c.src.var):
                    assumed.append(c.src.label)
                break
    names = " -> ".join(n for _, n in cycle + cycle[:1])
    note = (f"; {', '.join(assumed)} {'has' if len(assumed) == 1 else 'have'} no dependencies in the FMU's "
            "modelDescription, so each is taken to depend on every input (FMI's rule): if one does not, say so in "
            f"its component table, e.g. feedthrough = {{ {assumed[0].split('.', 1)[1]} = [] }}") if assumed else ""
    return [f"algebraic loop {names}: each output depends on the next one's input at the same instant "
            f"({'; '.join(links)}); add delay = 1 to one of these connections to use its source's previous-tick "
            "value (an FMU declares which outputs depend on which inputs in its ModelStructure, a block in its "
            f"'feedthrough' attribute){note}"]


def _find_cycle(nodes: dict[Node, set[Node]]) -> list[Node] | None:
    """One cycle of the graph (node -> the nodes it needs), in the direction of the data, or None."""
    state: dict[Node, int] = {}
    stack: list[Node] = []

    def visit(n: Node) -> list[Node] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(nodes[n]):
            if state.get(m) == 1:
                return stack[stack.index(m):][::-1]  # m needs ... needs n needs m: the data flows n -> ... -> m -> n
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in nodes:
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


def plan(system: SystemDescription) -> TickPlan:
    """The order of work in a tick of ``system`` (which :func:`loop_problems` found loop-free).

    The topological sort is stable: among the nodes that are ready, stepped components in file
    order come before blocks in the declared order, so a system without feedthrough keeps its
    declared block order exactly."""
    nodes, deps, _ = _graph(system)
    stepped = list(system.stepped)
    rank = {node: (stepped.index(node[1]) if node[0] == "stepped" else len(stepped) + system.order.index(node[1]))
            for node in nodes}
    needs = {n: set(p) for n, p in nodes.items()}
    feeds: dict[Node, list[Node]] = {n: [] for n in nodes}
    for n, ps in nodes.items():
        for p in ps:
            feeds[p].append(n)
    ready = [(rank[n], n) for n, ps in needs.items() if not ps]
    heapq.heapify(ready)
    late: list[Node] = []
    while ready:
        _, n = heapq.heappop(ready)
        late.append(n)
        for m in feeds[n]:
            needs[m].discard(n)
            if not needs[m]:
                heapq.heappush(ready, (rank[m], m))
    if len(late) != len(nodes):  # pragma: no cover - the loader refuses loops first
        raise ValueError(loop_problems(system)[0])
    position = {n: i for i, n in enumerate(late)}
    early, final = [], []
    for name in stepped:
        node = ("stepped", name)
        if node not in position:
            early.append(name)
            final.append(name)
            continue
        if _read_early(system, deps, name, position):
            early.append(name)
        if not _inputs_final(system, deps, name, position):
            final.append(name)
    return TickPlan(early, late, final)


def _read_early(system: SystemDescription, deps: dict[str, dict[str, tuple[str, ...]]], name: str,
                position: dict[Node, int]) -> bool:
    """Does anything before this component's place in the order read one of its outputs?"""
    mine = position[("stepped", name)]
    for c in system.connections:
        if c.delay or c.src.component != name:
            continue
        kind = "block" if c.dst.component in system.blocks else "stepped"
        at = position.get((kind, c.dst.component))
        if at is not None and at < mine:
            return True
    return False


def _inputs_final(system: SystemDescription, deps: dict[str, dict[str, tuple[str, ...]]], name: str,
                  position: dict[Node, int]) -> bool:
    """Are all this component's inputs final when they are set at its place in the order?"""
    mine = position[("stepped", name)]
    for c in system.connections:
        if c.dst.component != name or c.delay:
            continue
        producer = _producer(system, deps, c)
        if producer is not None and position[producer] > mine:
            return False
    return True
