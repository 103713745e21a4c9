"""Turn Modelica's implicit equations into explicit functions a fixed-step integrator can call.

A Modelica model states `0 = f(der(x), x, z, u, p)`; an FMU's integrator needs `der(x) = F(x, u, p)`
and the algebraic variables `z = G(x, u, p)`. We sort the equations into blocks with CasADi's
block-triangular (Dulmage-Mendelsohn) permutation and solve each block symbolically. Blocks must
be linear in their unknowns (true for mechanics written as `M(q) ddq = rhs`): solving them in
closed form gives generated C code with no Newton iteration inside the 2 ms step.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .frontend import FlatModel, ModelicaError, Variable


@dataclass
class ExplicitModel:
    """The model as CasADi functions over the FMU's contiguous value layout."""

    flat: FlatModel
    free_params: list[Variable]
    calc_params: list[Variable]
    states: list[Variable]
    inputs: list[Variable]
    algebraics: list[Variable]
    calculated_states: set[str]  # states set by initial equations rather than by their start
    calc_params_fn: ca.Function  # p_free -> p_calc
    ode_fn: ca.Function  # (x, u, p) -> der(x)
    alg_fn: ca.Function  # (x, u, p) -> z
    init_fn: ca.Function  # (x_start, u, p) -> x after the initial equations


def _sx_like(variables: list[Variable], prefix: str) -> ca.SX:
    return ca.vertcat(*[ca.SX.sym(f"{prefix}{v.name}") for v in variables]) if variables else ca.SX(0, 1)


def _mx_vec(symbols: list[ca.MX]) -> ca.MX:
    return ca.vertcat(*symbols) if symbols else ca.MX(0, 1)


def _solve_linear_blocks(
    residuals: ca.SX, unknowns: ca.SX, names: list[str], where: str
) -> ca.SX:
    """Solve `residuals(unknowns) = 0` block by block; every block must be linear in its unknowns."""
    n_eq, n_unk = residuals.numel(), unknowns.numel()
    if n_eq != n_unk:
        raise ModelicaError(
            f"{where}: {n_eq} equations for {n_unk} unknowns ({', '.join(names)}); "
            "the model must have exactly one equation per unknown"
        )
    if n_unk == 0:
        return ca.SX(0, 1)
    jac = ca.jacobian(residuals, unknowns)
    sparsity = jac.sparsity()
    rank = ca.sprank(sparsity)
    if rank < n_unk:
        raise ModelicaError(
            f"{where}: the equations are structurally singular (rank {rank} < {n_unk}); "
            f"check that every one of {', '.join(names)} is determined by some equation"
        )
    nb, rowperm, colperm, rowblock, colblock, _, _ = sparsity.btf()
    solved = [None] * n_unk
    known_syms: list[ca.SX] = []
    known_vals: list[ca.SX] = []
    for b in range(nb):
        rows = rowperm[rowblock[b] : rowblock[b + 1]]
        cols = colperm[colblock[b] : colblock[b + 1]]
        res_b = ca.vertcat(*[residuals[r] for r in rows])
        unk_b = ca.vertcat(*[unknowns[c] for c in cols])
        if known_syms:
            res_b = ca.substitute(res_b, ca.vertcat(*known_syms), ca.vertcat(*known_vals))
        a = ca.jacobian(res_b, unk_b)
        if ca.depends_on(a, unk_b):
            block_names = ", ".join(names[c] for c in cols)
            raise ModelicaError(
                f"{where}: nonlinear algebraic loop in {block_names}; the exporter solves only "
                "blocks that are linear in their unknowns (rewrite, e.g. as M(q)*der(v) = rhs)"
            )
        b0 = ca.substitute(res_b, unk_b, ca.SX.zeros(unk_b.shape))
        sol = -b0 / a if len(cols) == 1 else ca.solve(a, -b0)
        for i, c in enumerate(cols):
            solved[c] = sol[i]
            known_syms.append(unknowns[c])
            known_vals.append(sol[i])
    # Each block was solved in terms of the unknowns of the blocks before it (whatever the
    # triangular direction); substituting to a fixed point leaves only x, u and p.
    result = ca.vertcat(*solved)
    for _ in range(nb + 1):
        if not ca.depends_on(result, unknowns):
            return result
        result = ca.substitute(result, unknowns, result)
    raise ModelicaError(f"{where}: could not order the equation blocks (cyclic dependency)")


def make_explicit(flat: FlatModel) -> ExplicitModel:
    """Build the explicit ODE, algebraic and initialization functions of a flat model."""
    where = f"class {flat.name}"
    params = flat.of_kind("parameter")
    free = [p for p in params if not isinstance(p.start, ca.MX)]
    calc = [p for p in params if isinstance(p.start, ca.MX)]
    for p in free:
        if p.start is None:
            raise ModelicaError(f"{where}: parameter {p.name} has no value; give it a default (`= ...`)")
    states, inputs, algs = flat.of_kind("state"), flat.of_kind("input"), flat.of_kind("algebraic")

    # SX symbols in the FMU's layout order; MX -> SX by calling an MX function on SX arguments.
    x, u, z = _sx_like(states, "x_"), _sx_like(inputs, "u_"), _sx_like(algs, "z_")
    xdot = _sx_like(states, "der_")
    p_free = _sx_like(free, "p_")

    # Calculated parameters may refer to each other: substitute until none is left.
    calc_mx = _mx_vec([p.symbol for p in calc])
    free_mx = _mx_vec([p.symbol for p in free])
    calc_expr = _mx_vec([p.start for p in calc])
    for _ in range(len(calc) + 1):
        if not calc or not ca.depends_on(calc_expr, calc_mx):
            break
        calc_expr = ca.substitute(calc_expr, calc_mx, calc_expr)
    else:
        raise ModelicaError(f"{where}: parameter bindings are circular among {', '.join(p.name for p in calc)}")
    p_calc_value = ca.Function("cp", [free_mx], [calc_expr])(p_free) if calc else ca.SX(0, 1)
    # The model functions see calculated parameters as symbols of their own: the FMU computes
    # them once when a parameter changes, not on every right-hand-side evaluation.
    p_all = ca.vertcat(p_free, _sx_like(calc, "p_"))

    mx_args = [
        _mx_vec([flat.der_symbols[s.name] for s in states]),
        _mx_vec([v.symbol for v in states]),
        _mx_vec([v.symbol for v in inputs]),
        _mx_vec([v.symbol for v in algs]),
        _mx_vec([p.symbol for p in free] + [p.symbol for p in calc]),
    ]
    residual_fn = ca.Function("res", mx_args, [_mx_vec(flat.equations)])
    residuals = residual_fn(xdot, x, u, z, p_all)

    unknowns = ca.vertcat(xdot, z)
    unknown_names = [f"der({s.name})" for s in states] + [a.name for a in algs]
    sol = _solve_linear_blocks(residuals, unknowns, unknown_names, where)
    xdot_expr, z_expr = sol[: len(states)], sol[len(states) :]

    # Initialization: fixed states take their start; initial equations determine the others.
    x_start = _sx_like(states, "x0_")
    init_residuals = ca.SX(0, 1)
    if flat.initial_equations:
        init_fn_mx = ca.Function("ires", mx_args, [_mx_vec(flat.initial_equations)])
        init_residuals = init_fn_mx(xdot_expr, x, u, z_expr, p_all)
    init_unknown_idx = [i for i in range(len(states)) if init_residuals.numel() and ca.depends_on(init_residuals, x[i])]
    for i in init_unknown_idx:
        if states[i].fixed:
            raise ModelicaError(
                f"{where}: state {states[i].name} has fixed=true and also appears in an initial equation; "
                "remove one of the two"
            )
    x_init = []
    starts = []
    for i, s in enumerate(states):
        starts.append(x_start[i] if not isinstance(s.start, ca.MX) else ca.Function("s", [mx_args[4]], [s.start])(p_all))
    x_known = ca.vertcat(*starts) if states else ca.SX(0, 1)
    if init_unknown_idx:
        unk = ca.vertcat(*[x[i] for i in init_unknown_idx])
        others = [i for i in range(len(states)) if i not in init_unknown_idx]
        res = init_residuals
        if others:
            res = ca.substitute(res, ca.vertcat(*[x[i] for i in others]), ca.vertcat(*[x_known[i] for i in others]))
        init_sol = _solve_linear_blocks(res, unk, [states[i].name for i in init_unknown_idx], f"{where} (initial equations)")
        lookup = dict(zip(init_unknown_idx, [init_sol[k] for k in range(len(init_unknown_idx))], strict=True))
        x_init = [lookup.get(i, x_known[i]) for i in range(len(states))]
    else:
        if init_residuals.numel():
            raise ModelicaError(f"{where}: initial equations must determine states, but none appears in them")
        x_init = [x_known[i] for i in range(len(states))]
    x_init_expr = ca.vertcat(*x_init) if states else ca.SX(0, 1)

    return ExplicitModel(
        flat=flat,
        free_params=free,
        calc_params=calc,
        states=states,
        inputs=inputs,
        algebraics=algs,
        calculated_states={states[i].name for i in init_unknown_idx},
        calc_params_fn=ca.Function("calc_params", [p_free], [p_calc_value]),
        ode_fn=ca.Function("ode", [x, u, p_all], [xdot_expr]),
        alg_fn=ca.Function("alg", [x, u, p_all], [z_expr]),
        init_fn=ca.Function("init", [x_start, u, p_all], [x_init_expr]),
    )
