"""Modelica front end: pymoca parses and flattens, its CasADi backend turns equations into symbols.

Everything pymoca-specific lives here, so a pymoca upgrade touches one file. The rest of the
exporter sees a :class:`FlatModel`: variables with their Modelica attributes (unit, description,
start, min, max) and the equations as CasADi residuals.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import pymoca.ast
import pymoca.parser
import pymoca.tree
from pymoca.backends.casadi import generator as _casadi_generator

# pymoca 0.12.0 maps a Modelica call `f(x)` to the CasADi *method* `x.f()`. Modelica's inverse
# trigonometric functions have other method names in CasADi, so pymoca reports them as
# "Unknown function". This one table teaches it the names; nothing else patches pymoca.
# (casadi 3.6.7 is pinned because with 3.8 pymoca also looks for the removed `__div__`.)
_casadi_generator.OP_MAP.update(
    {
        "atan": "arctan",
        "asin": "arcsin",
        "acos": "arccos",
        "atan2": "__arctan2__",
    }
)


class ModelicaError(Exception):
    """A model cannot be exported; the message names the file or class and what to change."""


@dataclass
class Variable:
    """One scalar of the flat model with the attributes an FMU's modelDescription needs."""

    name: str
    kind: str  # "parameter", "state", "algebraic", "input"
    symbol: ca.MX
    unit: str = ""
    description: str = ""
    public: bool = True
    is_output: bool = False
    start: float | ca.MX | None = None  # a number, or an expression of parameters
    fixed: bool = False
    min: float = -float("inf")
    max: float = float("inf")


@dataclass
class FlatModel:
    """A flattened Modelica class as residual equations `0 = f(der(x), x, z, u, p)`."""

    name: str
    description: str
    variables: list[Variable]
    der_symbols: dict[str, ca.MX]  # state name -> its der() symbol
    equations: list[ca.MX]
    initial_equations: list[ca.MX] = field(default_factory=list)

    def of_kind(self, kind: str) -> list[Variable]:
        return [v for v in self.variables if v.kind == kind]


def _attr(value: object) -> object:
    """pymoca wraps attribute values in `Primary` nodes; unwrap to the plain Python value."""
    return getattr(value, "value", value)


def parse_package(package_dir: Path) -> pymoca.ast.Tree:
    """Parse every `.mo` file of a package folder into one pymoca tree.

    Files are parsed one by one so that a syntax error names its own file and line.
    """
    package_dir = Path(package_dir)
    files = sorted(package_dir.rglob("*.mo"))
    if not files:
        raise ModelicaError(f"no .mo files in {package_dir}: point --package at a Modelica package folder")
    tree = None
    for path in files:
        try:
            part = pymoca.parser.parse(path.read_text())
        except pymoca.parser.ModelicaSyntaxError as err:
            line = err.args[1][1] if len(err.args) > 1 else "?"
            column = err.args[1][2] if len(err.args) > 1 else "?"
            raise ModelicaError(f"{path}:{line}:{column}: Modelica syntax error: {err.args[0]}") from None
        if part is None:
            raise ModelicaError(f"{path}: the parser returned nothing; is the file empty?")
        if tree is None:
            tree = part
        else:
            tree.extend(part)
    return tree


def model_classes(tree: pymoca.ast.Tree, package: str) -> dict[str, str]:
    """Short name -> full name of every `model` class in the package (what can become an FMU)."""
    root = tree.classes[package]
    return {name: f"{package}.{name}" for name, cls in root.classes.items() if cls.type == "model"}


def flatten(tree: pymoca.ast.Tree, full_name: str, source: Path) -> FlatModel:
    """Flatten one class and pair its attribute metadata with its CasADi equations."""
    try:
        flat = pymoca.tree.flatten(tree, pymoca.ast.ComponentRef.from_string(full_name))
        # pymoca prints progress and warnings to stdout; keep the exporter's output readable.
        with contextlib.redirect_stdout(io.StringIO()):
            casadi_model = _casadi_generator.generate(tree, full_name)
    except Exception as err:  # pymoca raises bare Exceptions for unsupported constructs
        raise ModelicaError(
            f"{source}: class {full_name}: unsupported by the exporter (pymoca CasADi backend): {err}. "
            "Supported: continuous-time equations with Real variables, parameters, der(), "
            "if-expressions, min/max/abs, elementary functions, initial equations."
        ) from None
    flat_class = flat.classes[full_name]
    meta = flat_class.symbols

    if getattr(casadi_model, "delay_states", None):
        raise ModelicaError(f"{source}: class {full_name}: delay() is not supported")
    for attr in ("discrete_states", "constants"):
        for var in getattr(casadi_model, attr, []) or []:
            if attr == "discrete_states":
                raise ModelicaError(
                    f"{source}: class {full_name}: discrete variable {var.symbol.name()} is not supported "
                    "(the exporter handles continuous-time models only)"
                )

    variables: list[Variable] = []
    outputs = set(casadi_model.outputs)

    def make(var, kind: str) -> Variable:
        name = var.symbol.name()
        if var.symbol.numel() != 1:
            raise ModelicaError(f"{source}: class {full_name}: array variable {name} is not supported; use scalars")
        sym_meta = meta.get(name)
        if var.python_type is not float:
            raise ModelicaError(
                f"{source}: class {full_name}: {name} is a {var.python_type.__name__}; only Real variables are supported"
            )
        unit = str(_attr(sym_meta.unit) or "") if sym_meta is not None else ""
        start = var.value if kind == "parameter" else var.start
        if isinstance(start, ca.MX) and start.is_constant():
            start = float(ca.DM(start))
        if not isinstance(start, ca.MX):
            start = None if start is None else float(start)
        return Variable(
            name=name,
            kind=kind,
            symbol=var.symbol,
            unit=unit,
            description=(sym_meta.comment if sym_meta is not None else "") or "",
            public=(sym_meta is None or sym_meta.visibility.name.lower() == "public"),
            is_output=name in outputs,
            start=start,
            fixed=bool(var.fixed) if kind == "state" else False,
            min=float(var.min) if not isinstance(var.min, ca.MX) else -float("inf"),
            max=float(var.max) if not isinstance(var.max, ca.MX) else float("inf"),
        )

    for var in casadi_model.parameters:
        variables.append(make(var, "parameter"))
    for var in casadi_model.states:
        variables.append(make(var, "state"))
    for var in casadi_model.alg_states:
        variables.append(make(var, "algebraic"))
    for var in casadi_model.inputs:
        variables.append(make(var, "input"))

    der_symbols = {s.symbol.name(): d.symbol for s, d in zip(casadi_model.states, casadi_model.der_states, strict=True)}
    return FlatModel(
        name=full_name.split(".")[-1],
        description=flat_class.comment or "",
        variables=variables,
        der_symbols=der_symbols,
        equations=list(casadi_model.equations),
        initial_equations=list(casadi_model.initial_equations),
    )
