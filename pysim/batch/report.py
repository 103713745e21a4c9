"""report.png: the answer of a study as a picture, plus the numbers behind it.

Two layouts, chosen from the study:

* a grid over one or two keys: the metric over the grid (lines / a heat map
  with the values written in the cells, blank where the metric is missing, e.g.
  a run that never rotated);
* anything sampled (Monte Carlo, LHS, Sobol, lists): a histogram of the metric
  with min / median / max marked (and the [report] band shaded, with the
  fraction of runs inside it), next to the samples in the plane of two varied
  keys coloured by the metric, with the sampling region's boundary if the region
  can draw it (``boundary()``).  Runs without a value are drawn as grey crosses
  and counted, never silently dropped.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from pysim.batch.study import Study
from pysim.cosim.folder_kind import RESULTS_FILE

REPORT_FILE = "report.png"


def _column(tab: dict[str, list[Any]], key: str) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in tab[key]], dtype=float)


def statistics(study: Study, tab: dict[str, list[Any]]) -> dict[str, Any]:
    """min/median/max of the report metric and, with a band, the fraction of all runs inside it."""
    metric = study.report.get("metric") or (study.metrics[0] if study.metrics else None)
    if metric is None:
        return {}
    y = _column(tab, metric)
    ok = np.isfinite(y)
    n = len(y)
    stats: dict[str, Any] = {"metric": metric, "runs": n, "with_value": int(ok.sum()),
                             "completed": sum(s == "completed" for s in tab["status"])}
    if ok.any():
        stats.update(min=float(np.min(y[ok])), median=float(np.median(y[ok])), max=float(np.max(y[ok])))
    band = study.report.get("band")
    if band is not None:
        inside = ok & (y >= band[0]) & (y <= band[1])
        stats.update(band=list(band), in_band=int(inside.sum()), fraction_in_band=float(inside.sum() / n) if n else None)
    return stats


def write_report(out_dir: Path, study: Study, region: Any = None) -> tuple[list[Path], dict[str, Any]]:
    """Draw report.png from results.parquet; returns ([paths], statistics)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pyarrow.parquet as pq

    tab = pq.read_table(Path(out_dir) / RESULTS_FILE).to_pydict()
    stats = statistics(study, tab)
    if not stats:
        return [], {}
    metric = stats["metric"]
    keys = list(study.keys)
    title = Path(study.source).stem
    if study.method == "grid" and 1 <= len(keys) <= 2:
        fig = _grid_figure(plt, study, tab, metric, keys)
    else:
        fig = _sampled_figure(plt, study, tab, metric, keys, region, stats)
    fig.suptitle(f"{title}: {metric} ({stats['with_value']} of {stats['runs']} runs with a value)")
    path = Path(out_dir) / REPORT_FILE
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path], stats


def _grid_figure(plt: Any, study: Study, tab: dict[str, list[Any]], metric: str, keys: list[str]) -> Any:
    y = _column(tab, metric)
    vary = {v.key: list(v.values or ()) for v in study.vary}
    fig, ax = plt.subplots(figsize=(7.5, 5.5), layout="constrained")
    if len(keys) == 1:
        x = _column(tab, keys[0])
        ax.plot(x, y, "o-")
        ax.set_xlabel(keys[0])
        ax.set_ylabel(metric)
        return fig
    kx, ky = keys[1], keys[0]  # the last key varies fastest: columns
    xs, ys = vary[kx], vary[ky]
    grid = np.full((len(ys), len(xs)), np.nan)
    for run, val in zip(tab["run"], y, strict=True):
        if run < len(xs) * len(ys):
            grid[run // len(xs), run % len(xs)] = val
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    for i in range(len(ys)):
        for j in range(len(xs)):
            text = "none" if math.isnan(grid[i, j]) else f"{grid[i, j]:.3g}"
            ax.text(j, i, text, ha="center", va="center", color="0.35" if math.isnan(grid[i, j]) else "k",
                    fontsize=8, bbox={"fc": "white", "alpha": 0.6, "lw": 0} if not math.isnan(grid[i, j]) else None)
    fig.colorbar(im, ax=ax, label=metric)
    return fig


def _sampled_figure(plt: Any, study: Study, tab: dict[str, list[Any]], metric: str, keys: list[str], region: Any,
                    stats: dict[str, Any]) -> Any:
    y = _column(tab, metric)
    ok = np.isfinite(y)
    plane = _plane_keys(study, keys)
    fig, axes = plt.subplots(1, 2 if plane else 1, figsize=(13 if plane else 7, 5.2), layout="constrained",
                             squeeze=False)
    ax = axes[0, 0]
    if ok.any():
        ax.hist(y[ok], bins=min(40, max(5, int(ok.sum() ** 0.5))), color="0.6", edgecolor="0.3")
        for name, style in (("min", ":"), ("median", "-"), ("max", "--")):
            ax.axvline(stats[name], color="C3", ls=style, label=f"{name} {stats[name]:.3g}")
    band = stats.get("band")
    if band:
        ax.axvspan(band[0], band[1], color="C2", alpha=0.12,
                   label=f"[{band[0]:g}, {band[1]:g}]: {100 * stats['fraction_in_band']:.1f} % of runs")
    ax.set_xlabel(metric)
    ax.set_ylabel("runs")
    missing = int((~ok).sum())
    ax.set_title(f"{missing} runs without a value" if missing else "every run has a value", fontsize=10)
    if ax.get_legend_handles_labels()[0]:  # none when no run has a value and there is no band
        ax.legend(fontsize=8)
    if plane:
        kx, ky = plane
        ax2 = axes[0, 1]
        x, yv = _column(tab, kx), _column(tab, ky)
        sc = ax2.scatter(x[ok], yv[ok], c=y[ok], s=10, cmap="viridis")
        if (~ok).any():
            ax2.scatter(x[~ok], yv[~ok], marker="x", color="0.5", s=14, label="no value")
            ax2.legend(fontsize=8)
        fig.colorbar(sc, ax=ax2, label=metric)
        curve = _boundary(study, region, kx, ky)
        if curve is not None:
            ax2.plot(*curve, color="k", lw=1.0)
        ax2.set_xlabel(kx)
        ax2.set_ylabel(ky)
        ax2.set_title("samples" + (" and the region's boundary" if curve is not None else ""), fontsize=10)
    return fig


def _plane_keys(study: Study, keys: list[str]) -> tuple[str, str] | None:
    if "x" in study.report and "y" in study.report:
        return study.report["x"], study.report["y"]
    if study.region is not None and len(study.region.args) >= 2:
        a, b = list(study.region.args.values())[:2]
        return a, b
    return (keys[0], keys[1]) if len(keys) >= 2 else None


def _boundary(study: Study, region: Any, kx: str, ky: str) -> tuple[np.ndarray, np.ndarray] | None:
    if region is None or study.region is None or not callable(getattr(region, "boundary", None)):
        return None
    by_key = {key: arg for arg, key in study.region.args.items()}
    if kx not in by_key or ky not in by_key:
        return None
    curve = region.boundary()
    return np.asarray(curve[by_key[kx]]), np.asarray(curve[by_key[ky]])
