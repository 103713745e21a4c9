"""Batch co-simulation: studies of many runs on a local process pool or a Dask cluster.

``python -m pysim batch STUDY.toml --out DIR`` (see docs/batch.md and docs/dask.md).
This package knows no plant family: regions, providers and metrics are named in
the study file as "module:callable" / summary keys.
"""
