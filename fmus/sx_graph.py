"""A walk over CasADi's SX expression graphs, for the exporter's passes that fold a value up them.

Why a walk of its own: a user's model may nest deeper than Python's recursion limit, so the passes
(fmus/parametric.py's hoisting, fmus/linear_ode.py's test of affinity) go through an explicit stack,
and each node must be visited once: the graphs share subexpressions.
"""

from __future__ import annotations

from collections.abc import Container, Iterator

import casadi as ca


def post_order(root: ca.SX, done: Container[int]) -> Iterator[ca.SX]:
    """Each node under ``root`` whose ``element_hash`` is not in ``done``, after its dependencies.
    The caller records each node it is given in ``done`` (its table of results) before asking for
    the next, so that a node shared by several parents comes once; ``done`` may hold the nodes of
    earlier roots."""
    stack = [root]
    while stack:
        e = stack[-1]
        if e.element_hash() in done:
            stack.pop()
            continue
        pending = [e.dep(k) for k in range(e.n_dep()) if e.dep(k).element_hash() not in done]
        if pending:
            stack.extend(pending)
            continue
        yield e
        stack.pop()
