"""Run one case of a study inside a worker process and turn it into a small row.

Why a runner object: a worker loads the base system once at start (imports
the block modules, reads and caches the FMUs' model descriptions, unzips the
FMUs) and then only re-applies each case's overrides; the engine re-uses the
unzipped binaries, so a case costs its simulation plus ~2 ms of loading
(measured on the Fig. 5 system: 2 ms load, 90 ms for 30 s simulated).

A row is what goes back to the parent: run, seed, the sampled values, status,
error, wall_s and the requested metrics - a few hundred bytes, never the
trace, unless the study asks to keep that run's trace (then Parquet bytes).
"""

from __future__ import annotations

import io
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pysim.batch import engine
from pysim.batch.sampling import Case
from pysim.batch.study import Study

PROBE_TICKS = 10


@dataclass(frozen=True)
class Payload:
    """The base system's files, shipped to workers that may not see the parent's disk (Dask).

    ``fmus`` maps an FMU component to (file name, bytes); the runner writes them
    once per worker process and points the components at the copies.
    """

    system_text: str
    fmus: dict[str, tuple[str, bytes]]


def make_payload(study: Study, system: Any) -> Payload:
    """Read the base system file and its FMUs (done once, in the parent).  A base system that is an
    SSP, or includes one, goes as its resolved TOML: the FMUs travel as bytes, the SSP need not."""
    text = study.system.read_text() if study.system.suffix == ".toml" else None
    if text is None or "include" in tomllib.loads(text):
        text = system.to_toml()
    return Payload(text, {name: (path.name, path.read_bytes()) for name, path in engine.fmu_paths(system).items()})


def trace_parquet(result: engine.Result) -> bytes:
    """A run's trace as Parquet bytes (time + every recorded signal, float64)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({name: result.data[:, j] for j, name in enumerate(result.columns)})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    return buf.getvalue()


class CaseRunner:
    """Loads the base system once (see module docstring) and runs cases on it."""

    def __init__(self, study: Study, payload: Payload | None = None) -> None:
        self.study = study
        self.system_path = study.system
        self.fmu_overrides: dict[str, str] = {}
        if payload is not None:
            self._tmp = tempfile.TemporaryDirectory(prefix="pysim-batch-")
            folder = Path(self._tmp.name)
            self.system_path = folder / f"{study.system.stem}.toml"  # an SSP base arrives as its resolved TOML
            self.system_path.write_text(payload.system_text)
            for comp, (name, data) in payload.fmus.items():
                (folder / f"{comp}-{name}").write_bytes(data)
                self.fmu_overrides[f"{comp}.fmu"] = str(folder / f"{comp}-{name}")
        # The one full load: raises the engine's own error if the base system is broken.
        self.base = engine.load(self.system_path, overrides={**self.fmu_overrides, **study.overrides},
                                step=study.step, stop_time=study.stop_time)
        if study.traces != "none":  # importing pyarrow costs ~0.5 s: start-up's bill, not the first kept run's
            import pyarrow.parquet  # noqa: F401  (loaded here, used by the runs)

    def _load(self, overrides: dict[str, Any], stop_time: float | None = None) -> Any:
        """A variant of the base system: re-checked from the loaded base, not re-read from disk
        (1.7 ms instead of 4.5 ms for Fig. 5, measured; the traces are bit-identical)."""
        return engine.load(self.base, overrides=overrides, stop_time=stop_time)

    def probe(self) -> dict[str, Any]:
        """A few ticks of the base system: which summary keys exist, and the expected cost per tick."""
        step, n_ticks = engine.timing(self.base)
        t0 = time.perf_counter()
        system = self._load(self.study.overrides, stop_time=PROBE_TICKS * step)
        result = engine.simulate(system)
        return {"summary_keys": sorted(result.summary) if result.summary else [],
                "has_summary": result.summary is not None, "probe_status": result.status,
                "probe_error": result.error, "probe_wall_s": time.perf_counter() - t0,
                "n_ticks": n_ticks}

    def run(self, case: Case) -> tuple[dict[str, Any], bytes | None]:
        """The row of ``case`` (never raises for a failing run) and its trace if the study keeps it."""
        study = self.study
        row: dict[str, Any] = {"run": case.run, "seed": case.seed, **case.values}
        t0 = time.perf_counter()
        trace = None
        summary: dict[str, Any] | None = None
        try:
            system = self._load(case.overrides)
            result = engine.simulate(system)
            status, error, summary = result.status, result.error, result.summary
            if study.keeps_trace(case.run, status):
                trace = trace_parquet(result)
        except engine.SystemFileError as exc:
            status, error = "failed", str(exc)
        except Exception as exc:  # a block or the summary choking on this case's numbers
            status, error = "failed", f"{type(exc).__name__}: {exc}"
        row.update(status=status, error=error, wall_s=time.perf_counter() - t0)
        for m in study.metrics:
            row[m] = summary.get(m) if summary else None
        return row, trace
