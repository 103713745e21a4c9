"""Which knowns each unknown of the FMU depends on, from the structure of the CasADi expressions.

FMI 3.0's ModelStructure lists, for every output, state derivative and initial unknown, the
value references it depends on (section 2.4.8), and importers use them to order a co-simulation
and to detect algebraic loops: a missing entry would let a master read an output before setting
the input it feeds through, so these come from the equations' Jacobian sparsity, never by hand.
The knowns are, in continuous-time and step mode, the inputs and the continuous states; in
initialization mode, the inputs and the variables with initial="exact" (free parameters and
states with a start value).
"""

from __future__ import annotations

import casadi as ca

from .explicit_ode import ExplicitModel
from .layout import FmuVariable


def _depends(expr: ca.SX, knowns: list[tuple[str, ca.SX]]) -> list[list[str]]:
    """For each entry of expr, the names of the knowns it structurally depends on, in the given order."""
    if expr.numel() == 0:
        return []
    if not knowns:
        return [[] for _ in range(expr.numel())]
    jac = ca.jacobian(expr, ca.vertcat(*[s for _, s in knowns])).sparsity()
    rows, cols = jac.get_triplet()
    result: list[list[str]] = [[] for _ in range(expr.numel())]
    for r, c in sorted(zip(rows, cols, strict=True)):
        result[r].append(knowns[c][0])
    return result


def dependencies(model: ExplicitModel, variables: list[FmuVariable]) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """(continuous, initial): for each state, algebraic variable, derivative and calculated parameter,
    the names of the exposed knowns it depends on, in continuous-time mode and in initialization mode."""
    exposed = {v.name for v in variables if v.exposed}
    by_name = {v.name: v for v in variables}
    x = ca.SX.sym("x", len(model.states))
    u = ca.SX.sym("u", len(model.inputs))
    p_free = ca.SX.sym("p", len(model.free_params))
    p_calc = model.calc_params_fn(p_free) if model.calc_params else ca.SX(0, 1)
    p = ca.vertcat(p_free, p_calc)
    state_names = [s.name for s in model.states]
    alg_names = [z.name for z in model.algebraics]
    der_names = [f"der({n})" for n in state_names]

    def unknowns(xv: ca.SX) -> tuple[list[str], ca.SX]:
        # a model without algebraics has a 1x0 alg_fn output, which vertcat would count as a row
        parts = [model.alg_fn(xv, u, p)] if alg_names else []
        return alg_names + der_names, ca.vertcat(*parts, model.ode_fn(xv, u, p))

    # Continuous-time: the states and inputs are known; a state depends on itself.
    names, expr = unknowns(x)
    knowns = [(n, x[i]) for i, n in enumerate(state_names)] + [(v.name, u[i]) for i, v in enumerate(model.inputs)]
    continuous = dict(zip(names, _depends(expr, knowns), strict=True))
    continuous.update({n: [n] for n in state_names})

    # Initialization: the start values of the settable states, the inputs and the free parameters
    # are known; states computed by initial equations, algebraics and derivatives follow from them.
    x_start = ca.SX.sym("x0", len(model.states))
    x_init = model.init_fn(x_start, u, p) if model.states else ca.SX(0, 1)
    names, expr = unknowns(x_init)
    names, expr = names + state_names, ca.vertcat(expr, x_init)
    names, expr = names + [q.name for q in model.calc_params], ca.vertcat(expr, p_calc)
    knowns = [(n, x_start[i]) for i, n in enumerate(state_names) if by_name[n].initial == "exact"]
    knowns += [(v.name, u[i]) for i, v in enumerate(model.inputs)]
    knowns += [(q.name, p_free[i]) for i, q in enumerate(model.free_params)]
    initial = dict(zip(names, _depends(expr, knowns), strict=True))

    def visible(table: dict[str, list[str]]) -> dict[str, list[str]]:
        # A hidden (protected) known cannot be set, so to the importer it is a constant.
        return {k: [n for n in deps if n in exposed] for k, deps in table.items()}

    return visible(continuous), visible(initial)
