"""Dask: a LocalCluster, and a real `dask scheduler` with two real `dask worker` processes on 127.0.0.1,
each giving the same table as the local pool, bit for bit (wall_s aside)."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pysim.batch.command import run_batch
from pysim.batch.worker import child_env
from tests.batch_support import crashy_system, fig5_random_study, table_without_wall, write

pytestmark = pytest.mark.slow


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def scheduler(tmp_path):
    """`dask scheduler` + `dask worker --nworkers 2 --nthreads 1`, as separate processes."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    worker = [sys.executable, "-m", "distributed.cli.dask_worker"]
    logs = [(tmp_path / name).open("w") for name in ("scheduler.log", "workers.log")]
    procs = [subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                              stdout=logs[0], stderr=subprocess.STDOUT, env=child_env())]
    try:
        procs.append(subprocess.Popen(worker + [address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard",
                                                "--local-directory", str(tmp_path / "dask-workers")],
                                      stdout=logs[1], stderr=subprocess.STDOUT, env=child_env()))
        from dask.distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        for f in logs:
            f.close()


@pytest.fixture(scope="module")
def crashy_fmu(tmp_path_factory) -> Path:
    from tests.c_fmus import build_c_fmu

    return build_c_fmu("Crashy", tmp_path_factory.mktemp("c_fmus"))


def test_dask_local_cluster_equals_the_local_pool(fmu_dir, tmp_path):
    p = fig5_random_study(tmp_path, runs=10, stop_time=2.0)
    local = run_batch(p, tmp_path / "pool", workers=2, progress=False, report=False)
    dask = run_batch(p, tmp_path / "dask", workers=2, dask="local", progress=False, report=False)
    assert local.exit_code == dask.exit_code == 0
    assert table_without_wall(tmp_path / "pool" / "results.parquet").equals(
        table_without_wall(tmp_path / "dask" / "results.parquet"))


def test_real_scheduler_and_two_workers_equal_the_local_pool_with_crashes(fmu_dir, crashy_fmu, tmp_path, scheduler):
    """The crashing FMU on Dask: a crashed row (same text as locally), the Dask workers survive."""
    system = crashy_system(tmp_path, crashy_fmu)
    p = write(tmp_path / "s.toml", f'system = "{system}"\n[vary."crash.x"]\nvalues = [0.0, 2.0, 0.5, 3.0, 0.7, 0.9]\n')
    run_batch(p, tmp_path / "pool", workers=1, progress=False, report=False)
    out = run_batch(p, tmp_path / "dask", dask=scheduler, progress=False, report=False)
    a = table_without_wall(tmp_path / "pool" / "results.parquet")
    b = table_without_wall(tmp_path / "dask" / "results.parquet")
    assert a.equals(b)
    assert b.column("status").to_pylist().count("crashed") == 2
    import json

    env = json.loads((tmp_path / "dask" / "study.json").read_text())["environment"]
    assert env["scheduler"] == scheduler and env["dask_workers"] == 2
    # the same cluster runs the Fig. 5 study next: the workers are still there
    f = fig5_random_study(tmp_path / "fig5", runs=8, stop_time=2.0)
    run_batch(f, tmp_path / "fig5-pool", workers=2, progress=False, report=False)
    run_batch(f, tmp_path / "fig5-dask", dask=scheduler, progress=False, report=False)
    assert table_without_wall(tmp_path / "fig5-pool" / "results.parquet").equals(
        table_without_wall(tmp_path / "fig5-dask" / "results.parquet"))
    assert set(pq.read_table(tmp_path / "fig5-dask" / "results.parquet").column("status").to_pylist()) == {"completed"}
    assert out.exit_code == 1


def test_dask_kills_a_hanging_run_and_goes_on(fmu_dir, crashy_fmu, tmp_path):
    """On Dask the worker thread's supervised process is killed at the timeout, like the local pool's."""
    system = crashy_system(tmp_path, crashy_fmu, sleeper=True)
    p = write(tmp_path / "s.toml", f'system = "{system}"\n[run]\ntimeout_s = 5.0\n'
                                   '[vary."sleeper.hang"]\nvalues = [0.0, 1.0, 0.0, 0.0]\n')
    out = run_batch(p, tmp_path / "dask", workers=2, dask="local", progress=False, report=False)
    rows = pq.read_table(tmp_path / "dask" / "results.parquet").to_pylist()
    assert [r["status"] for r in rows] == ["completed", "timeout", "completed", "completed"]
    assert "timeout_s = 5 s" in rows[1]["error"] and rows[1]["wall_s"] >= 5.0
    assert out.exit_code == 1
