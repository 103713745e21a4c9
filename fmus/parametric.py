"""Parameter-only subexpressions of the equations, computed once per parameter change.

Why: a co-simulation step of the Acrobot evaluates its derivatives 16 times (four RK4 sub-steps of
four stages), and each evaluation recomputed the products of parameters in M(q) and the gravity
terms (m_a l_u l_ca, g (m_a l_u + m_u l_cu), ...), which change only when a parameter is set.
Here each largest subexpression that depends on the parameters alone becomes a symbol of its
own, evaluated by a separate function when the parameters change. The same operations run on the
same operands, only fewer times, so the FMU's numbers stay bit for bit the same.
"""

from __future__ import annotations

import casadi as ca

from .sx_graph import post_order


def split_parametric(expr: ca.SX, p: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(``expr`` with its largest parameter-only subexpressions replaced by symbols, those symbols,
    their definitions in ``p``).  Bare parameters and constants stay as they are."""
    params = {p[i].element_hash() for i in range(p.numel())}
    memo: dict[int, tuple[ca.SX, bool]] = {}
    symbols: list[ca.SX] = []
    definitions: list[ca.SX] = []
    hoisted: dict[int, ca.SX] = {}

    def hoist(e: ca.SX) -> ca.SX:
        if e.is_symbolic() or e.is_constant():
            return e
        h = e.element_hash()
        if h not in hoisted:
            s = ca.SX.sym(f"pp{len(symbols)}")
            symbols.append(s)
            definitions.append(e)
            hoisted[h] = s
        return hoisted[h]

    def visit(root: ca.SX) -> tuple[ca.SX, bool]:
        for e in post_order(root, memo):
            h = e.element_hash()
            if e.is_symbolic() or e.is_constant():
                memo[h] = (e, e.is_constant() or h in params)
                continue
            deps = [memo[e.dep(k).element_hash()] for k in range(e.n_dep())]
            if all(only for _, only in deps):
                memo[h] = (e, True)
            else:
                args = [hoist(d) if only else d for d, only in deps]
                memo[h] = (ca.SX.unary(e.op(), args[0]) if len(args) == 1 else ca.SX.binary(e.op(), *args), False)
        return memo[root.element_hash()]

    out = []
    for i in range(expr.numel()):
        e, only = visit(expr[i])
        out.append(hoist(e) if only else e)
    return (ca.vertcat(*out) if out else ca.SX(0, 1), ca.vertcat(*symbols) if symbols else ca.SX(0, 1),
            ca.vertcat(*definitions) if definitions else ca.SX(0, 1))
