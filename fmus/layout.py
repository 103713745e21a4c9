"""The FMU's variables: value references, causality, variability and initial, decided in one place.

The C layer (fmus/c/model.h) indexes one Real array by value reference in the order
free parameters | calculated parameters | states | inputs | algebraics | state derivatives |
max_internal_step | integrator_order; the modelDescription and the generated model.c both read this layout so
they cannot disagree.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .explicit_ode import ExplicitModel
from .frontend import ModelicaError, Variable
from .units import per_second

MAX_INTERNAL_STEP = "max_internal_step"
INTEGRATOR_ORDER = "integrator_order"
# 0.5 ms: four RK4 sub-steps of the bench's 2 ms loop, where the Acrobot's free swing matches a
# 1e-12 scipy reference to 8e-9 rad over 10 s (tests/test_fmu_fidelity.py).
DEFAULT_MAX_INTERNAL_STEP = 0.5e-3
# Below 1 ns the sub-step count of any sensible communication step overflows long before the
# result improves; the C layer enforces this min like every Modelica min.
MIN_INTERNAL_STEP = 1e-9


@dataclass(frozen=True)
class FmuVariable:
    """A Real variable as the FMU presents it."""

    vr: int
    source: Variable
    causality: str  # parameter, calculatedParameter, input, output, local
    variability: str  # tunable, continuous
    initial: str | None  # exact, calculated, or None (inputs)
    exposed: bool  # listed in modelDescription.xml
    start: float  # value the C layer starts from
    derivative_of: str | None = None  # for der(x): the state's name

    @property
    def name(self) -> str:
        return self.source.name


def layout(model: ExplicitModel, linear: bool = False) -> list[FmuVariable]:
    """Every Real variable of the model in value-reference order; ``linear``: its derivatives are affine
    in its states and inputs, everywhere or between switches (fmus/linear_ode.py), so its integrator
    may, and by default does, take the exact step."""
    result: list[FmuVariable] = []

    def add(var: Variable, causality: str, variability: str, initial: str | None, exposed: bool,
            derivative_of: str | None = None) -> None:
        start = var.start if isinstance(var.start, float) else 0.0
        result.append(FmuVariable(len(result), var, causality, variability, initial, exposed, start, derivative_of))

    for p in model.free_params:
        add(p, "parameter", "tunable", "exact", p.public)
    for p in model.calc_params:
        add(p, "calculatedParameter", "tunable", "calculated", p.public)
    # Every state is listed, protected ones too: Model Exchange hands them to the importer's solver.
    for x in model.states:
        settable = x.name not in model.calculated_states and not isinstance(x.start, ca.MX)
        add(x, "output" if x.is_output else "local", "continuous", "exact" if settable else "calculated", True)
    for u in model.inputs:
        add(u, "input", "continuous", None, True)
    for z in model.algebraics:
        add(z, "output" if z.is_output else "local", "continuous", "calculated", z.public)
    for x in model.states:
        der = Variable(name=f"der({x.name})", kind="derivative", symbol=x.symbol, unit=per_second(x.unit) if x.unit else "",
                       description=f"time derivative of {x.name}")
        add(der, "local", "continuous", "calculated", True, derivative_of=x.name)
    # The integrator's own parameters: not in any equation, so they come after every slice the
    # CasADi functions read. Tunable: fmi2DoStep reads them at each step.
    for reserved in (MAX_INTERNAL_STEP, INTEGRATOR_ORDER):
        if any(v.name == reserved for v in result):
            raise ModelicaError(f"{model.flat.name}: the name '{reserved}' is reserved for the FMU's "
                                "integrator parameters; rename the model's variable")
    step = Variable(name=MAX_INTERNAL_STEP, kind="parameter", symbol=ca.MX.sym(MAX_INTERNAL_STEP), unit="s",
                    description="largest Runge-Kutta sub-step inside fmi2DoStep (Co-Simulation): a step h runs "
                                "ceil(h / max_internal_step) equal sub-steps" +
                                ("; not used by the exact step (integrator_order = 0)" if linear else ""),
                    start=DEFAULT_MAX_INTERNAL_STEP, min=MIN_INTERNAL_STEP)
    add(step, "parameter", "tunable", "exact", True)
    methods = ("4 (classical RK4) or 6 (Butcher's 7-stage method: as accurate at a 4x larger max_internal_step, "
               "in fewer evaluations)")
    if linear:
        methods = ("0 (the default for this model, affine in its states and inputs: the exact solution of its ODE "
                   "over the step with the inputs held, by the matrix exponential, no sub-steps; a step across a "
                   "switch of min, max or abs is taken in exact pieces, the switch located), " + methods)
    order = Variable(name=INTEGRATOR_ORDER, kind="parameter", symbol=ca.MX.sym(INTEGRATOR_ORDER), unit="",
                     description=f"method of fmi2DoStep: {methods}",
                     start=0.0 if linear else 4.0, min=0.0 if linear else 4.0, max=6.0)
    add(order, "parameter", "tunable", "exact", True)
    return result
