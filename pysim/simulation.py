"""The stepwise API: a run you advance, look into and change as it goes.

Why: fmpy's FMU objects, Ecos's ``step()``/``step_until()`` and OMSimulator's ``stepUntil`` let
a user advance a co-simulation, read values and change inputs mid-run; a Gymnasium environment,
a notebook or a bench script needs the same of a whole system.  :func:`start` gives a
:class:`Simulation` over the same master, the same schedules and the same run folder as
:func:`pysim.simulate`, which is ``start`` + ``advance()`` to the end + ``result()``: advancing in
pieces gives the same trace bit for bit (tests/test_stepwise.py).  See docs/stepwise.md.

    with pysim.start(system) as sim:
        sim.advance(to=1.0)
        sim.set("controller.I", 5.0)
        sim.step(250)
        sim.get("plant.q_u"), sim.time
        result = sim.result()
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pysim import api
from pysim.cosim.component import coerce
from pysim.cosim.errors import RunFolderError, RunInterrupted
from pysim.cosim.master import Master
from pysim.cosim.run_folder import SYSTEM_FILE, RunFolder, os_problem, write_text_atomic
from pysim.cosim.spec import BlockSpec, SystemDescription
from pysim.cosim.trace import FORMATS


class NoSuchVariable(KeyError):
    """A name the system does not have (a KeyError whose message reads as written)."""

    def __str__(self) -> str:
        return str(self.args[0])


#: how far a requested time may lie from a tick and still be that tick (relative to the step)
TICK_TOLERANCE = 1e-9


class Simulation:
    """One run, advanced by :meth:`step` and :meth:`advance` (see module docstring).

    Time is the master's integer tick: ``time == ticks * step`` exactly.  The run ends at the
    system's stop time, at a failure (the call that met it raises the error, with the files
    written and :meth:`result` ready), at an interrupt (re-raised, as by ``simulate``), or when
    it is closed early (status ``"stopped"``).  Closing frees the FMUs."""

    def __init__(self, system: SystemDescription, out: str | Path | None = None, *, overwrite: bool = False,
                 plots: bool = False, title: str | None = None, progress: Callable[[int, int], None] | None = None,
                 progress_every: int | None = None, trace: str = "csv", native: bool | None = None) -> None:
        if not isinstance(system, SystemDescription):
            raise TypeError(f"start() takes a loaded system, not {type(system).__name__} {system!r:.80}; "
                            "load it first: pysim.start(pysim.load(\"path/to/system.toml\"))")
        if trace not in FORMATS:
            raise ValueError(f"trace={trace!r}: choose one of {', '.join(FORMATS)}")
        self.system = system
        self.out, self.plots, self.title = out, plots, title or Path(system.source).stem
        self._result: api.Result | None = None
        self.folder = RunFolder.claim(out, overwrite) if out is not None else None
        self.sink: api._TraceSink | None = None
        self._signals_held = api._Signals.hold()  # for the run's life: see api._Signals
        try:
            if self.folder is not None:
                self.folder.add_files([SYSTEM_FILE])
                self.folder.write_run_json({"status": "running", "system": system.source,
                                            "ticks_planned": system.n_ticks})
                write_text_atomic(self.folder.path / SYSTEM_FILE, system.to_toml())
                if trace != "none":
                    self.sink = api._TraceSink(self.folder.path, ["time"] + [ep.label for ep in system.recording], trace)
                    self.folder.add_files([self.sink.path.name])
                    if self.sink.error is not None:
                        raise RunFolderError(str(self.folder.path), str(self.sink.error.strerror))
            self.master = Master(system, native)
            with api._Signals():
                self.master.start(self.sink, progress, progress_every or max(1, system.n_ticks // 200),
                                  flush_seconds=api._flush_seconds(system))
        except (OSError, RunFolderError) as exc:
            error = exc if isinstance(exc, RunFolderError) else RunFolderError(str(out), os_problem(exc))
            if self.folder is not None:
                api._record_folder_failure(system, self.folder, error)
            self._release()
            raise error from None
        except BaseException:
            self._release()
            raise

    # ------------------------------------------------------------ time
    @property
    def step_size(self) -> float:
        return self.system.step

    @property
    def ticks(self) -> int:
        """Ticks done: the run is at ``t = ticks * step``."""
        return self.master.ticks

    @property
    def time(self) -> float:
        return self.master.time

    @property
    def status(self) -> str:
        """"running" until the run ends, then the result's status."""
        return self.master.status

    def step(self, n: int = 1) -> None:
        """Advance ``n`` ticks (never past the stop time)."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 0:
            raise ValueError(f"step(n): n must be a whole number of ticks >= 0, got {n!r}")
        self._advance_to(self.ticks + n)

    def advance(self, to: float | None = None) -> None:
        """Advance to time ``to`` (default: the stop time).  ``to`` must be a tick, ``k * step``
        (within 1e-9 of a step): a time between ticks is refused with the two ticks around it,
        since a fixed-step master cannot stop there; to go by ticks, use :meth:`step`."""
        self._advance_to(self.system.n_ticks if to is None else self._tick_of(to))

    def _tick_of(self, to: float) -> int:
        h, n = self.system.step, self.system.n_ticks
        if isinstance(to, bool) or not isinstance(to, (int, float)) or not math.isfinite(to):
            raise ValueError(f"advance(to=...): a time in seconds, got {to!r}")
        k = round(to / h)
        if abs(to - k * h) > TICK_TOLERANCE * h:
            below = math.floor(to / h)
            raise ValueError(f"advance(to={to!r}): not a tick of the {h} s step; the ticks around it are "
                             f"t = {below * h!r} s and {(below + 1) * h!r} s (or use step(n))")
        if k < self.ticks:
            raise ValueError(f"advance(to={to!r}): the run is already at t = {self.time!r} s; it only goes forward")
        if k > n:
            raise ValueError(f"advance(to={to!r}): past the stop time {self.system.stop_time!r} s")
        return k

    def _advance_to(self, k: int, failures_raise: bool = True) -> None:
        if k == self.ticks and self.status != "stopped":
            return
        if not self.master.running:
            raise RuntimeError(f"the run has ended ({self.status} at t = {self.time!r} s); start a new one")
        with api._Signals():
            self.master.advance(k)
        self._end_if_over(failures_raise)

    def _end_if_over(self, failures_raise: bool = True) -> None:
        """Once the run is over (its last tick, a failure, an interrupt): write the files, free
        the components, and raise what ended it (an interrupt always, as ``simulate`` does; a
        failure when ``failures_raise``)."""
        m = self.master
        if m.running and m.ticks < self.system.n_ticks:
            return
        exc = m.exception
        result = self.result()
        if isinstance(exc, (KeyboardInterrupt, RunInterrupted)):
            exc.result = result  # type: ignore[attr-defined]
            raise exc
        if failures_raise and exc is not None:
            raise exc

    # ------------------------------------------------------------ values
    def _variable(self, label: str) -> tuple[str, str, Any]:
        if not isinstance(label, str) or "." not in label:
            raise NoSuchVariable(f"{label!r}: name a variable as component.name, e.g. \"plant.q_u\"")
        comp, name = label.split(".", 1)
        spec = self.system.components.get(comp)
        if spec is None:
            raise NoSuchVariable(f"no component '{comp}'; components: {', '.join(self.system.components)}")
        var = spec.resolve(name)
        if var not in spec.variables:
            names = [spec.role_of(v) for v in spec.variables]
            raise NoSuchVariable(f"component '{comp}' has no variable '{name}'; it has: {', '.join(names)}")
        return comp, var, spec

    def get(self, label: str) -> Any:
        """The value of ``component.name`` at the current time: any variable of a stepped
        component (an FMU's parameters too), a block's ports."""
        comp, var, spec = self._variable(label)
        layout = self.master.layout
        slot = layout.source_of(comp, var) if layout is not None else None
        if slot is not None:
            return float(layout.s[slot])
        if isinstance(spec, BlockSpec):
            raise NoSuchVariable(f"'{label}' is not a port of block '{comp}' the run holds")
        if not self.master.running:
            raise RuntimeError(f"the run has ended and its components are freed; '{label}' was not recorded")
        return self.master.components[comp].get([var])[0]

    def settable(self) -> list[str]:
        """What :meth:`set` takes now: constant block inputs, unconnected inputs and tunable
        parameters of stepped components."""
        layout = self.master.layout
        out = [f"{c}.{p}" for (c, p) in layout.constants] if layout is not None else []
        for name, spec in self.system.stepped.items():
            driven = set(layout.inputs.get(name, ())) if layout is not None else set()
            for v in spec.variables.values():
                if (v.causality == "input" and v.name not in driven) or (
                        v.causality == "parameter" and v.variability == "tunable"):
                    if v.type in ("Real", "Integer", "Boolean"):
                        out.append(f"{name}.{spec.role_of(v.name)}")
        return out

    def set(self, label: str, value: Any) -> None:
        """Change ``component.name`` from the next tick on: a block input given a constant, an
        unconnected input of an FMU or a Python component, or a tunable parameter.  Anything else
        (a connected input, an output, a fixed parameter) is refused by name, with what can be set.
        The change is in the run's events (events.json)."""
        if not self.master.running:
            raise RuntimeError(f"the run has ended ({self.status} at t = {self.time!r} s); nothing can be set")
        comp, var, spec = self._variable(label)
        layout = self.master.layout
        variable = spec.variables[var]
        if (comp, var) in layout.constants:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"'{label}' is a Real block input; got {value!r}")
            layout.s[layout.constants[(comp, var)]] = float(value)
        else:
            refused = self._why_not_settable(comp, var, spec, variable)
            if refused:
                raise ValueError(f"'{label}' cannot be set mid-run: {refused}; settable now: {', '.join(self.settable())}")
            typed, problem = coerce(variable, value)
            if problem:
                raise ValueError(f"'{label}' {problem}")
            self.master.components[comp].set({var: typed})
        self.master.events.append({"t": self.time, "block": comp, "event": "set", "variable": label.split(".", 1)[1],
                                   "value": value})

    def _why_not_settable(self, comp: str, var: str, spec: Any, variable: Any) -> str | None:
        layout = self.master.layout
        if isinstance(spec, BlockSpec):
            if var in spec.inputs:
                return "it is connected (only a block input given a constant in the system file can be set)"
            return "it is a block output"
        if var in layout.inputs.get(comp, ()):
            return "it is an input driven by a connection"
        if variable.type not in ("Real", "Integer", "Boolean"):
            return f"a {variable.type} cannot be changed mid-run"
        if variable.causality == "input":
            return None
        if variable.causality == "parameter" and variable.variability == "tunable":
            return None
        if variable.causality == "parameter":
            return ("it is a fixed parameter: set it before the run, "
                    f"pysim.load(..., overrides={{\"{comp}.{spec.role_of(var)}\": ...}})")
        return f"it is a{'n' if variable.causality[0] in 'aeiou' else ''} {variable.causality}"

    # ------------------------------------------------------------ the end
    def result(self) -> api.Result:
        """The run's :class:`pysim.Result`, as ``simulate`` gives it; ends the run where it is
        (status "stopped" before the stop time) and writes the run folder.  Idempotent."""
        if self._result is None:
            self._result = self._finish()
        return self._result

    def _finish(self) -> api.Result:
        system, master, folder, sink = self.system, self.master, self.folder, self.sink
        try:
            trace = master.finish()
            if sink is not None:
                sink.close()  # the trace is complete on disk before run.json says so
            result = api._result(system, trace, folder)
            result.warnings += api._component_warnings(master)
            if sink is not None:
                api._note_trace_on_disk(result, folder, sink, system.step)
            result.summary = api._summary(system, trace, result)
            if folder is not None:
                api._write_outputs(system, trace, result, folder, self.plots, self.title, master)
        except (OSError, RunFolderError) as exc:
            raise (exc if isinstance(exc, RunFolderError) else RunFolderError(str(self.out), os_problem(exc))) from None
        finally:
            self._release()
        return result

    def _release(self) -> None:
        if self._signals_held:
            self._signals_held = False
            api._Signals.release()
        if self.sink is not None:
            self.sink.close()
        if self.folder is not None:
            self.folder.release()
            self.folder = None

    def close(self) -> None:
        """End the run (if it is not over) and free its components; the result stays available."""
        self.result()

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._result is None:
            try:
                self.close()
            except Exception:
                if exc[0] is None:
                    raise


def start(system: SystemDescription, out: str | Path | None = None, **options: Any) -> Simulation:
    """A :class:`Simulation` of ``system`` at t = 0 (initialized, row 0 recorded); ``out`` and the
    options as for :func:`pysim.simulate`.  A failure while starting is raised (the run folder
    says so too)."""
    sim = Simulation(system, out, **options)
    sim._end_if_over()
    return sim


def run_whole(system: SystemDescription, out: str | Path | None = None, **options: Any) -> api.Result:
    """``start`` + ``advance()`` to the end + ``result()``, a failure kept in the result
    (:func:`pysim.simulate`)."""
    sim = Simulation(system, out, **options)
    sim._end_if_over(failures_raise=False)
    if sim.master.running:
        sim._advance_to(system.n_ticks, failures_raise=False)
    return sim.result()
