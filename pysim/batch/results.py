"""results.parquet: one row per run, columns in a fixed order.

Why fixed order and explicit types: the table must be identical whatever the
worker count, backend or completion order, so rows are sorted by run and the
columns are ``run, seed, <sampled keys in study order>, status, error, wall_s,
<metrics in study order>``.  A column's Arrow type follows its values (int,
float, bool, string, list of floats); a metric that is a dict or a mixed list
is stored as JSON text.  Traces (when kept) are one Parquet file per run in
``traces/``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from pysim.batch.study import Study
from pysim.cosim.folder_kind import RESULTS_FILE

TRACES_DIR = "traces"
FIXED = ("run", "seed")
STATUS = ("status", "error", "wall_s")


def columns(study: Study) -> list[str]:
    return [*FIXED, *study.keys, *STATUS, *study.metrics]


def _arrow_column(values: list[Any]) -> pa.Array:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, (list, tuple)) and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                            for x in v) for v in present):
        return pa.array([None if v is None else [float(x) for x in v] for v in values], pa.list_(pa.float64()))
    if present and any(isinstance(v, (dict, list, tuple)) for v in present):
        return pa.array([None if v is None else json.dumps(v) for v in values], pa.string())
    if present and all(isinstance(v, bool) for v in present):
        return pa.array(values, pa.bool_())
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.array(values, pa.int64())
    if present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    if not present:
        return pa.array(values, pa.null())
    return pa.array([None if v is None else str(v) for v in values], pa.string())


def table(study: Study, rows: Iterable[dict[str, Any]]) -> pa.Table:
    """The results table of ``rows`` (any order), sorted by run."""
    ordered = sorted(rows, key=lambda r: r["run"])
    fixed_types = {"run": pa.int64(), "seed": pa.int64(), "status": pa.string(), "error": pa.string(),
                   "wall_s": pa.float64()}
    return pa.table({c: pa.array([r.get(c) for r in ordered], fixed_types[c]) if c in fixed_types
                     else _arrow_column([r.get(c) for r in ordered]) for c in columns(study)})


def write_results(out_dir: Path, study: Study, rows: Iterable[dict[str, Any]]) -> Path:
    """Write results.parquet whole (to a temporary name first, so a reader never sees half a file)."""
    path = Path(out_dir) / RESULTS_FILE
    _write_whole(path, path.with_suffix(".parquet.tmp"), lambda tmp: pq.write_table(table(study, rows), tmp))
    return path


def write_trace(out_dir: Path, run: int, data: bytes) -> Path:
    """A kept trace, as the worker encoded it (Parquet bytes), to traces/run_NNNNNN.parquet."""
    folder = Path(out_dir) / TRACES_DIR
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"run_{run:06d}.parquet"
    _write_whole(path, path.with_suffix(".tmp"), lambda tmp: tmp.write_bytes(data))
    return path


def _write_whole(path: Path, tmp: Path, write: Callable[[Path], Any]) -> None:
    """``write(tmp)``, then rename it to ``path``: a reader sees the whole file or none, and a
    failure (a full disk) leaves no temporary file behind."""
    try:
        write(tmp)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
