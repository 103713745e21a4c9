"""Whether a model's derivatives are affine in its states and inputs, everywhere or between switches,
and the functions its exact step needs when they are.

Why: over a co-simulation step the inputs are held, so a model whose derivatives are
der(x) = A x + B u + c, with A, B and c functions of the parameters alone (a filter, a motor's
electrical part, the bench's washout), has an exact solution, x(t + h) = e^{A h} x + the integral of
e^{A s} (B u + c) over [0, h], that is x + (the integral of e^{A s} over [0, h]) der(x), with
der(x) taken at the step's start.  That replaces every Runge-Kutta stage of the step with one
evaluation of the derivatives and one matrix-vector product, and has no truncation error at any
step size; fmus/c/core.c computes the matrices (Van Loan's block exponential) when they change.

A saturation or a limit (min, max, abs of affine terms: ServoPID's torque limit) makes the model
affine *between switches*: the sign of each kink's argument picks the branch, and each pattern of
signs has its own A, B and c.  The exact step holds while no sign changes; a step that ends in
another region is taken again piece by piece, each switch located by bisection along the exact
trajectory (fmus/c/core.c).

The test is structural, not numeric: every operation on a term that depends on x or u must keep it
affine (a sum, a difference, a negation, a product with or a division by a parameter-only term) or
be one of those kinks.  A comparison, a sine or a product of two states anywhere makes the model
non-linear, so an if-expression whose Jacobian happens to be constant is never taken for affine.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .explicit_ode import ExplicitModel
from .sx_graph import post_order

# Operations that are affine in each of their arguments.
_AFFINE_OPS = frozenset({ca.OP_ADD, ca.OP_SUB, ca.OP_NEG, ca.OP_TWICE, ca.OP_ASSIGN})
# Piecewise-affine kinks: min and max switch where their arguments cross, abs where its argument does.
_KINK_OPS = frozenset({ca.OP_FMIN, ca.OP_FMAX, ca.OP_FABS})
# More switches than the bits of the FMU's region mask (a uint64_t) are not supported.
MAX_SWITCHES = 64


def affine_structure(expr: ca.SX, variables: ca.SX) -> list[ca.SX] | None:
    """The switching functions of ``expr`` when it is affine in ``variables`` between switches (an
    empty list when it is affine everywhere), each an affine expression whose sign picks a kink's
    branch; None when it is not piecewise affine."""
    var_hashes = {variables[i].element_hash() for i in range(variables.numel())}
    kind: dict[int, int] = {}  # 0: free of the variables, 1: affine in them between switches
    switches: list[ca.SX] = []

    for i in range(expr.numel()):
        for e in post_order(expr[i], kind):
            h = e.element_hash()
            if e.is_symbolic() or e.is_constant():
                kind[h] = 1 if h in var_hashes else 0
                continue
            deps = [e.dep(k) for k in range(e.n_dep())]
            kinds = [kind[d.element_hash()] for d in deps]
            op = e.op()
            if not any(kinds):
                kind[h] = 0
            elif op in _AFFINE_OPS or (op == ca.OP_MUL and sum(kinds) == 1) or (op == ca.OP_DIV and kinds[1] == 0):
                kind[h] = 1
            elif op in _KINK_OPS:
                switches.append(deps[0] if op == ca.OP_FABS else deps[0] - deps[1])
                kind[h] = 1
            else:
                return None
    return switches


@dataclass(frozen=True)
class ExactStep:
    """What the FMU's exact step calls: ``m_lin(x, u, p) -> A`` (n_x x n_x, dense, column-major: the
    Jacobian of der(x), constant between switches) and, for a model with switches,
    ``m_switch(x, u, p) -> s`` (one value per kink, whose sign picks its branch)."""

    lin: ca.Function
    switches: ca.Function | None

    @property
    def n_switch(self) -> int:
        return 0 if self.switches is None else self.switches.numel_out(0)


def exact_step(model: ExplicitModel) -> ExactStep | None:
    """The exact step's functions of ``model``, or None when its derivatives are not affine in its
    states and inputs (between switches, at most MAX_SWITCHES of them) or it has no states."""
    x, u, p = model.ode_fn.sx_in()
    if x.numel() == 0:
        return None
    rhs = model.ode_fn(x, u, p)
    switches = affine_structure(rhs, ca.vertcat(x, u))
    if switches is None or len(switches) > MAX_SWITCHES:
        return None
    lin = ca.Function("m_lin", [x, u, p], [ca.vec(ca.densify(ca.jacobian(rhs, x)))])
    return ExactStep(lin, ca.Function("m_switch", [x, u, p], [ca.vertcat(*switches)]) if switches else None)
