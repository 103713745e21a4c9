"""Wiring: the evaluation order of the blocks, the connections (each end checked for
causality, type and unit, each input driven once, a same-tick read of a later block refused
unless delayed), every block input driven, and the algebraic loops the feedthrough plan
cannot order (pysim.cosim.feedthrough)."""

from __future__ import annotations

from typing import Any

from pysim.cosim import feedthrough
from pysim.cosim.component import NUMERIC_TYPES, Variable
from pysim.cosim.load.context import Context, array_hint
from pysim.cosim.plugins import listing
from pysim.cosim.spec import Connection, Endpoint, SystemDescription

KEYS = {"from", "to", "delay", "convert"}


def block_order(ctx: Context, order: Any) -> list[str]:
    """The blocks' evaluation order within a tick: ``order = [...]`` if given (every block once,
    nothing else), else file order."""
    blocks = list(ctx.blocks)
    if order is None:
        return blocks
    if not isinstance(order, list) or not all(isinstance(x, str) for x in order):
        ctx.problems.append("order must be a list of block names")
        return []
    for x in order:
        if x not in ctx.components:
            ctx.problems.append(f"order: no component '{x}'; blocks: {listing(blocks)}")
        elif x not in blocks:
            ctx.problems.append(f"order: '{x}' is not a block; only blocks are ordered "
                                "(the others step together after them)")
    dup = sorted({x for x in order if order.count(x) > 1})
    if dup:
        ctx.problems.append(f"order lists {dup} more than once")
    missing = [b for b in blocks if b not in order]
    if missing:
        ctx.problems.append(f"order does not list the blocks {missing}")
    return list(order)


def _endpoint(ctx: Context, text: Any, where: str, direction: str) -> tuple[Endpoint, Variable] | None:
    """Parse and check one side of a connection (direction 'from' or 'to')."""
    ref = ctx.component_ref(text, where, f"'{direction}' must be")
    if ref is None:
        return None
    comp, name, spec = ref
    wanted = "output" if direction == "from" else "input"
    var = spec.variables.get(spec.resolve(name))
    available = spec.names_with_causality(wanted)
    if comp in ctx.blocks:
        if var is None or var.causality != wanted:
            other = var is not None
            why = (f"'{name}' is an {var.causality} of block '{comp}', a connection goes from an output to an input"
                   if other else f"block '{comp}' has no {wanted} '{name}'")
            ctx.problems.append(f"{where}: {why}; {wanted}s of '{comp}': {listing(available)}")
            return None
        return Endpoint(comp, name, name), var
    if var is None:
        ctx.problems.append(
            f"{where}: component '{comp}' ({spec.title}) has no variable '{name}'"
            + (f" (role -> '{spec.resolve(name)}')" if name in spec.roles else "")
            + array_hint(spec.variables, spec.resolve(name))
            + f"; its {wanted}s: {listing(available)}")
        return None
    if var.causality != wanted:
        ctx.problems.append(
            f"{where}: cannot connect {direction} '{text}': it has causality '{var.causality}' "
            f"(a connection goes from an output to an input); {wanted}s of '{comp}': {listing(available)}")
        return None
    if var.type not in NUMERIC_TYPES:
        ctx.problems.append(f"{where}: '{text}' is a {var.type}; only Real, Integer and Boolean signals can be "
                            "connected (set String values with parameters/start)")
        return None
    return Endpoint(comp, name, var.name), var


def connections(ctx: Context, raw: Any, order: list[str]) -> list[Connection]:
    """``[[connections]]`` checked; then every block input not driven by a constant or a
    connection is reported (once: not again if a connection to it was itself broken)."""
    if not isinstance(raw, list):
        ctx.problems.append("connections must be an array of tables: [[connections]] from = ..., to = ...")
        return []
    position = {b: i for i, b in enumerate(order)}
    result: list[Connection] = []
    driven: dict[tuple[str, str], str] = {}
    attempted: set[str] = set()  # 'to' of every connection, even broken ones: no second error for those
    for comp, spec in ctx.blocks.items():
        for k in spec.constants:
            driven[(comp, k)] = f"constant {spec.constants[k]} (components.{comp}.inputs)"
    for i, item in enumerate(raw):
        where = f"connection #{i + 1}"
        if not isinstance(item, dict):
            ctx.problems.append(f"{where} must be a table")
            continue
        if "from" in item and "to" in item:
            where += f" ({item['from']} -> {item['to']})"
        attempted.add(str(item.get("to")))
        unknown = set(item) - KEYS
        if unknown:
            hint = "; a top-level 'order = [...]' must be written before the first [table]" if "order" in unknown else ""
            ctx.problems.append(f"{where}: unknown keys {sorted(unknown)}; allowed: {listing(KEYS)}{hint}")
        src = _endpoint(ctx, item.get("from"), where, "from")
        dst = _endpoint(ctx, item.get("to"), where, "to")
        delay = item.get("delay", 0)
        convert = item.get("convert", False)
        if delay not in (0, 1) or isinstance(delay, bool):
            ctx.problems.append(f"{where}: delay must be 0 or 1, got {delay!r}")
            continue
        if not isinstance(convert, bool):
            ctx.problems.append(f"{where}: convert must be true or false, got {convert!r}")
            continue
        if src is None or dst is None:
            continue
        (src, s_var), (dst, d_var) = src, dst
        if s_var.type != d_var.type:
            if not (convert and d_var.type == "Real"):
                hint = (" (add convert = true to use it as a Real)" if d_var.type == "Real"
                        else "; only Integer/Boolean -> Real converts, and only with convert = true")
                ctx.problems.append(f"{where}: type mismatch: {src.label} is {s_var.type} but {dst.label} "
                                    f"is {d_var.type}{hint}")
                continue
        u_src = s_var.unit.replace(" ", "") if s_var.unit else None
        u_dst = d_var.unit.replace(" ", "") if d_var.unit else None
        if u_src and u_dst and u_src != u_dst:
            ctx.problems.append(f"{where}: unit mismatch: {src.label} is in '{u_src}' but {dst.label} expects '{u_dst}'")
        key = (dst.component, dst.var)
        if key in driven:
            ctx.problems.append(f"{where}: input {dst.label} is already driven by {driven[key]}")
            continue
        driven[key] = src.label
        if src.component in position and dst.component in position and not delay:
            if position[src.component] >= position[dst.component]:
                ctx.problems.append(
                    f"{where}: block '{src.component}' is evaluated "
                    f"{'at the same time as' if src.component == dst.component else 'after'} "
                    f"'{dst.component}' (order {order}); add delay = 1 to use its previous-tick value, or reorder")
        result.append(Connection(src, dst, int(delay), bool(convert)))
    for comp, spec in ctx.blocks.items():
        for port in spec.inputs:
            if (comp, port) not in driven and f"{comp}.{port}" not in attempted:
                ctx.problems.append(
                    f"block input {comp}.{port} is not connected; connect it or give it a constant "
                    f"in [components.{comp}.inputs] {port} = ...")
    return result


def loop_problems(ctx: Context, system: SystemDescription) -> None:
    """The feedthrough plan of the finished system: a loop of direct feedthrough with no delay
    is refused here, at load, rather than met by the first tick."""
    ctx.problems += feedthrough.loop_problems(system)
