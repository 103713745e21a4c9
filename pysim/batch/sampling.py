"""Turn a study's sampling scheme into concrete cases, one per run.

Why seeds belong to runs: run ``i`` draws from its own generator, seeded by
``numpy.random.SeedSequence(seed).spawn(...)[i]`` (built directly as
``SeedSequence(seed, spawn_key=(i,))``, which is the same sequence), so its
values depend only on the study seed and ``i`` - never on the worker count,
the backend, the order of completion or ``--runs``.  The ``seed`` column holds
the 63-bit integer the run's generator is seeded with, so one row can be
reproduced alone: ``numpy.random.default_rng(row.seed)``.

All cases are drawn in the parent before anything runs (microseconds each),
which is also what lets a region that rejects everything be reported before
the first simulation.  Latin hypercube and Sobol designs are joint over all
runs by construction; they come from one generator seeded with the study seed
(so there ``--runs`` changes the design).
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from pysim.batch.study import Study, StudyError, Vary


class RegionLike(Protocol):
    """What rejection sampling needs from a region (see docs/batch.md)."""

    def contains(self, **values: float) -> bool: ...


@dataclass(frozen=True)
class Case:
    """One run: its index, seed, the sampled values (by key) and every override it applies."""

    run: int
    seed: int
    values: dict[str, Any]
    overrides: dict[str, Any]


def run_seed(seed: int, run: int) -> int:
    """The integer run ``run``'s generator is seeded with (see module docstring)."""
    state = np.random.SeedSequence(seed, spawn_key=(run,)).generate_state(1, np.uint64)[0]
    return int(state) >> 1  # fits a signed 64-bit Parquet column


def _from_unit(v: Vary, u: float) -> float:
    """Map u in [0, 1) through the inverse CDF of ``v``'s distribution (truncated to its bounds)."""
    if v.distribution == "uniform":
        return float(v.low + (v.high - v.low) * u)
    from scipy.stats import norm

    lo = 0.0 if v.low is None else float(norm.cdf((v.low - v.mean) / v.std))
    hi = 1.0 if v.high is None else float(norm.cdf((v.high - v.mean) / v.std))
    return float(v.mean + v.std * norm.ppf(lo + (hi - lo) * u))


def _draw(v: Vary, rng: np.random.Generator) -> float:
    if v.distribution == "normal" and v.low is None and v.high is None:
        return float(rng.normal(v.mean, v.std))
    return _from_unit(v, float(rng.random()))


def _region_args(study: Study, values: dict[str, Any]) -> dict[str, float]:
    assert study.region is not None
    return {arg: values[key] for arg, key in study.region.args.items()}


def _random_values(study: Study, run: int, seed: int, region: RegionLike | None) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    if region is None:
        return {v.key: _draw(v, rng) for v in study.vary}
    assert study.region is not None
    for _ in range(study.region.max_tries):
        values = {v.key: _draw(v, rng) for v in study.vary}
        if region.contains(**_region_args(study, values)):
            return values
    raise StudyError(study.source, [
        f"the region {study.region.target} accepted none of {study.region.max_tries} proposals for run {run}; "
        f"check that the bounds of {', '.join(study.region.args.values())} overlap the region "
        f"(or raise [sampling.region] max_tries)"])


def _qmc_unit(study: Study) -> np.ndarray:
    from scipy.stats import qmc

    d = len(study.vary)
    rng = np.random.default_rng(np.random.SeedSequence(study.seed))
    if study.method == "lhs":
        sampler = qmc.LatinHypercube(d, scramble=study.scramble, rng=rng)
    else:
        sampler = qmc.Sobol(d, scramble=study.scramble, rng=rng)
    with warnings.catch_warnings():  # Sobol's balance warning for n not a power of 2: documented instead
        warnings.simplefilter("ignore")
        return sampler.random(study.runs)


def _overrides(study: Study, values: dict[str, Any]) -> dict[str, Any]:
    out = dict(study.overrides)
    also = {v.key: v.also for v in study.vary}
    for key, value in values.items():
        out[key] = value
        for other in also.get(key, ()):
            out[other] = value
    return out


def make_cases(study: Study, region: RegionLike | None = None) -> list[Case]:
    """Every run's case, in run order (raises StudyError if a region rejects all proposals)."""
    seeds = [run_seed(study.seed, i) for i in range(study.runs)]
    if study.method == "grid":
        keys = [v.key for v in study.vary]
        points = itertools.islice(itertools.product(*(v.values for v in study.vary)), study.runs)
        values = [dict(zip(keys, p, strict=True)) for p in points]
    elif study.method == "list":
        values = [dict(c) for c in study.cases[:study.runs]]
    elif study.method == "random":
        values = [_random_values(study, i, seeds[i], region) for i in range(study.runs)]
    else:
        unit = _qmc_unit(study)
        values = [{v.key: _from_unit(v, float(unit[i, j])) for j, v in enumerate(study.vary)}
                  for i in range(study.runs)]
    return [Case(i, seeds[i], vals, _overrides(study, vals)) for i, vals in enumerate(values)]
