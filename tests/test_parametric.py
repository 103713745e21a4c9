"""The exporter's hoisting of parameter-only subexpressions (fmus/parametric.py): same bits, fewer
operations per evaluation."""

from __future__ import annotations

import casadi as ca
import numpy as np

from fmus.build import PACKAGE_DIR
from fmus.explicit_ode import make_explicit
from fmus.frontend import flatten, parse_package
from fmus.parametric import split_parametric


def reduced_and_full(expr: ca.SX, x: ca.SX, p: ca.SX) -> tuple[ca.Function, ca.Function, int]:
    """(the expression as it is, the same through its hoisted form, how many terms were hoisted)."""
    reduced, pp, definitions = split_parametric(expr, p)
    full = ca.Function("full", [x, p], [expr])
    hoisted = ca.Function("hoisted", [x, p, pp], [reduced])
    params = ca.Function("params", [p], [definitions])
    return full, ca.Function("via", [x, p], [hoisted(x, p, params(p))]), pp.numel()


def test_parameter_only_terms_become_inputs_and_the_bits_stay():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 3)
    expr = ca.vertcat(ca.sin(x[0]) * (p[0] * p[1] + 2.0) - p[2], p[0] * p[2] / 3.0, x[1] * x[0] + p[1])
    full, via, n = reduced_and_full(expr, x, p)
    assert n == 2  # p0 p1 + 2 and p0 p2 / 3; the bare p2 and p1 stay parameters
    rng = np.random.default_rng(1)
    for _ in range(200):
        xv, pv = rng.normal(size=2) * 10, rng.normal(size=3) * 10
        assert np.array_equal(np.asarray(full(xv, pv)), np.asarray(via(xv, pv)))


def test_the_acrobots_derivatives_are_bit_for_bit_the_same_with_fewer_operations():
    tree = parse_package(PACKAGE_DIR)
    model = make_explicit(flatten(tree, "AcrobotCosim.Acrobot", PACKAGE_DIR / "Acrobot.mo"))
    xs, us, ps = model.ode_fn.sx_in()
    expr = ca.cse(model.ode_fn.call([xs, us, ps])[0])
    reduced, pp, definitions = split_parametric(expr, ps)
    full = ca.Function("full", [xs, us, ps], [expr])
    hoisted = ca.Function("hoisted", [xs, us, ps, pp], [reduced])
    params = ca.Function("params", [ps], [definitions])
    assert pp.numel() > 0 and hoisted.n_instructions() < full.n_instructions()
    rng = np.random.default_rng(2)
    for _ in range(200):  # any values: the claim is the same operations on the same operands
        xv, uv = rng.normal(size=xs.numel()) * 3, rng.normal(size=us.numel())
        pv = rng.uniform(0.01, 2.0, size=ps.numel())
        assert np.array_equal(np.asarray(full(xv, uv, pv)), np.asarray(hoisted(xv, uv, pv, params(pv))))


def test_a_graph_deeper_than_pythons_recursion_limit_is_split():
    x, p = ca.SX.sym("x"), ca.SX.sym("p")
    e = x
    for _ in range(5000):  # each node depends on the one before: 5000 levels
        e = e * p + x
    full, via, n = reduced_and_full(ca.vertcat(e, p * p), x, p)
    assert n == 1  # p*p; every other node reads x
    assert np.array_equal(np.asarray(full(0.3, 0.999)), np.asarray(via(0.3, 0.999)))
