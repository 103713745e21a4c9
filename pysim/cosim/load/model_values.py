"""Values a stepped component gives only once it is initialized (calculated parameters of a
derived model, parameters a start-state provider needs), read at load time and cached."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pysim.cosim.spec import ClassSpec, FMUSpec


def read_model_values(plant: FMUSpec | ClassSpec, roles: Sequence[str]) -> dict[str, float]:
    """Instantiate ``plant`` briefly, enter initialization mode and read ``roles``.

    Used at load time only for values the interface gives no number for (calculated
    parameters of a derived model, parameters a start-state provider needs).  A Python
    component is never instantiated at load (that could open a port): its declared start
    values are used.
    """
    if isinstance(plant, ClassSpec):
        values = {}
        for r in roles:
            var = plant.variables[plant.resolve(r)]
            if var.name in plant.start:
                values[r] = float(plant.start[var.name])
            elif var.start is not None:
                values[r] = float(var.start)
            else:
                raise KeyError(f"'{plant.name}' declares no start value for '{r}'")
        return values
    missing = [r for r in roles if plant.resolve(r) not in plant.variables]
    if missing:
        raise KeyError(f"'{plant.name}' ({plant.path.name}) has no variable(s) {missing}; map them with roles")
    names = [plant.resolve(r) for r in roles]
    stat = plant.path.stat()
    key = (plant.path, stat.st_size, stat.st_mtime_ns, plant.kind.fmi_version, plant.kind.interface,
           repr(sorted(plant.initial_values.items())),
           tuple(names))
    values = _model_values_cache.get(key)
    if values is None:
        comp = plant.create()
        try:
            comp.instantiate()
            comp.setup(0.0, 1.0, plant.initial_values)
            values = [float(v) for v in comp.get(names)]
        finally:
            comp.close()
        if len(_model_values_cache) >= 256:
            _model_values_cache.clear()
        _model_values_cache[key] = values
    return dict(zip(roles, values, strict=True))


#: What an FMU reported for the same file, interface and values set before initialization: a
#: batch loads the same plant with only its start state changed, and instantiating it to ask
#: cost ~3.5 ms of each Fig. 6 run (measured), more than the run's summary.
_model_values_cache: dict[tuple[Any, ...], list[float]] = {}
