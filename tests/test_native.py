"""The native stepping core against the pure-Python loop: same traces, same errors, same files.

Why bit-identity rather than a tolerance: the C core does not compute anything the Python loop
does not; it makes the same FMU calls in the same order on the same buffers.  Any difference,
even one ulp, means the schedule changed, so the check is exact, on every scenario in
scenarios/ (whichever are there), on a delayed connection, on Integer/Boolean FMU-to-FMU
connections, on a Python component among the FMUs, and on a failing FMU.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pysim
from pysim.cosim import native
from pysim.cosim.component import optional
from pysim.cosim.fmu_component import FMUComponent
from pysim.cosim.master import Master
from pysim.cosim.spec import ClassSpec

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.toml"))
H = 0.002
SLOW_TICKS = 20_000  # the ICPM scenarios' 80 000 and 1e6 ticks took 1-6 min for both loops, the 2 ms ones 0.5-4 s


def ticks(scenario: Path) -> float:
    sim = tomllib.loads(scenario.read_text()).get("simulation", {})
    return sim.get("stop_time", 0.0) / sim.get("step", 1.0)


def scenario_case(scenario: Path):
    """A scenario as a test case: marked slow when it has more ticks than SLOW_TICKS."""
    return pytest.param(scenario, id=scenario.stem, marks=pytest.mark.slow if ticks(scenario) > SLOW_TICKS else ())


def both(system: pysim.System, **kw) -> tuple[pysim.Result, pysim.Result]:
    return pysim.simulate(system, native=False, **kw), pysim.simulate(system, native=True, **kw)


def assert_same(a: pysim.Result, b: pysim.Result) -> None:
    assert (a.status, a.ticks, a.rows, a.columns, a.error) == (b.status, b.ticks, b.rows, b.columns, b.error)
    assert a.data.shape == b.data.shape and a.data.tobytes() == b.data.tobytes()  # bit for bit, NaN too
    assert a.events == b.events
    assert a.failed_component == b.failed_component


@pytest.mark.parametrize("scenario", [scenario_case(p) for p in SCENARIOS])
def test_every_scenario_gives_the_same_trace_bit_for_bit(fmu_dir, scenario):
    system = pysim.load(scenario)
    if any(isinstance(spec, ClassSpec) and optional(spec.cls, "clock") == "device" for spec in system.stepped.values()):
        # a device's own clock (HIL): no run repeats itself, in either loop, as the device ticks on its
        # own time, not the host's; both loops' HIL runs are tested by the chunk test below
        # and tests/test_hil_*.py, a missing bench by tests/test_hil_bridge.py
        pytest.skip(f"{scenario.name}: a device's clock, not bit-repeatable")
    a, b = both(system)
    assert a.status == "completed", a.error
    assert_same(a, b)


def test_delayed_connections_and_block_chains(fmu_dir):
    data = {"simulation": {"step": H, "stop_time": 2.0},
            "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 1.0}},
                           "src": {"block": "pysim.cosim.blocks:SineBlock",
                                   "parameters": {"amplitude": 0.01, "frequency": 2.0, "offset": 0.0}},
                           "echo": {"block": "test_master:Echo"}, "echo_now": {"block": "test_master:Echo"}},
            "order": ["echo", "echo_now", "src"],
            "connections": [{"from": "src.y", "to": "echo.u", "delay": 1},
                            {"from": "plant.q_u", "to": "echo_now.u", "delay": 1},
                            {"from": "echo.y", "to": "plant.tau"}]}
    a, b = both(pysim.load(data))
    assert a.status == "completed", a.error
    assert np.array_equal(b.signal("echo_now.y")[1:], b.signal("plant.q_u")[:-1])  # the delay is really there
    assert b.signal("plant.tau")[5] != 0.0  # and the chain drives the plant
    assert_same(a, b)


def test_integer_and_boolean_between_fmus_without_python_in_between(c_fmu_dir):
    typed = str(c_fmu_dir / "TypedIO.fmu")
    data = {"simulation": {"step": 0.01, "stop_time": 0.5},
            "components": {"typed": {"fmu": typed, "parameters": {"threshold": 0.5}}, "second": {"fmu": typed}},
            "connections": [{"from": "typed.counter", "to": "second.increment"},
                            {"from": "typed.above", "to": "second.invert"},
                            {"from": "typed.y", "to": "second.u"}]}
    a, b = both(pysim.load(data))
    assert a.status == "completed", a.error
    first = b.signal("typed.counter")
    assert np.array_equal(b.signal("second.counter"), np.cumsum(np.r_[0, first[:-1]]))  # Jacobi, as documented
    above = b.signal("typed.above")
    assert above[:-1].any() and not above[:-1].all()
    assert_same(a, b)


def test_a_python_component_among_the_fmus(fmu_dir):
    data = {"simulation": {"step": H, "stop_time": 3.0},
            "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 1.0, "q_a": 0.4}},
                           "washout": {"component": "python_washout:PythonWashout", "parameters": {"T": 0.01},
                                       "interface": "${FMU_DIR}/WashoutFilter.fmu"},
                           "twin": {"fmu": "${FMU_DIR}/WashoutFilter.fmu"}},
            "connections": [{"from": "plant.q_u", "to": "washout.q_u"}, {"from": "plant.q_a", "to": "washout.q_a"},
                            {"from": "plant.q_u", "to": "twin.q_u"}, {"from": "plant.q_a", "to": "twin.q_a"}]}
    a, b = both(pysim.load(data))
    assert a.status == "completed", a.error
    assert np.max(np.abs(b.signal("washout.dq_u"))) > 0.1  # the Python component really ran
    assert_same(a, b)


def crashy(c_fmu_dir: Path, with_block: bool) -> pysim.System:
    data = {"simulation": {"step": 0.01, "stop_time": 2.0},
            "components": {"crashy": {"fmu": str(c_fmu_dir / "Crashy.fmu"),
                                      "parameters": {"x": 2.0, "threshold": 1.0, "t_fault": 0.5, "mode": 3}}}}
    if with_block:
        data["components"]["echo"] = {"block": "test_master:Echo"}
        data["connections"] = [{"from": "crashy.y", "to": "echo.u"}]
    return pysim.load(data)


@pytest.mark.parametrize("with_block", [False, True], ids=["fmus only", "with a block"])
def test_a_failing_fmu_gives_the_same_error_in_both_loops(c_fmu_dir, tmp_path, with_block):
    a = pysim.simulate(crashy(c_fmu_dir, with_block), tmp_path / "py", native=False)
    b = pysim.simulate(crashy(c_fmu_dir, with_block), tmp_path / "c", native=True)
    assert b.status == "failed" and "crashy" in b.error and "fmi2DoStep" in b.error
    assert b.failed_component["log"], b.error  # the FMU's own message came through the Python logger
    assert math.isclose(b.time[-1], 0.5)
    assert_same(a, b)
    assert (tmp_path / "py" / "trace.csv").read_bytes() == (tmp_path / "c" / "trace.csv").read_bytes()


@pytest.mark.parametrize("error", ["ValueError", "KeyboardInterrupt"])
def test_a_raising_block_gives_the_same_result_in_both_loops(fmu_dir, tmp_path, error):
    """The C loop calls the blocks itself: a block's exception still becomes the Python loop's
    BlockError (block, time, cause), and Ctrl-C inside a block still interrupts the run."""
    data = {"simulation": {"step": H, "stop_time": 2.0},
            "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 1.0}},
                           "echo": {"block": "test_master:Echo"},
                           "probe": {"block": "test_master:Raiser", "parameters": {"t_fail": 0.5, "error": error}}},
            "connections": [{"from": "plant.q_u", "to": "echo.u"}, {"from": "echo.y", "to": "plant.tau"}]}
    system = pysim.load(data)
    if error == "KeyboardInterrupt":
        for use in (False, True):
            with pytest.raises(KeyboardInterrupt):
                pysim.simulate(system, tmp_path / str(use), native=use)
            assert pysim.folder_status(tmp_path / str(use))["status"] == "interrupted"
        return
    a, b = both(system)
    assert b.status == "failed" and "block 'probe' raised at t=0.5 s: ValueError: boom" in b.error
    assert b.rows == 250 and b.failed_component["component"] == "probe"
    assert_same(a, b)


@pytest.mark.parametrize("chunk_rows", [1, 7, 500, 501])
@pytest.mark.parametrize("scenario", ["fig5_injection", "bench_servo", pytest.param("hil_virtual", marks=pytest.mark.realtime)])
def test_trace_chunk_boundaries_change_nothing(fmu_dir, monkeypatch, scenario, chunk_rows):
    """Rows land in their chunks whatever the chunk size, in every loop: FMUs and blocks (fig5),
    FMU chains (bench_servo), a Python stepped component (hil_virtual: compared by shape only,
    it is device-clocked); the flushes see the same rows."""
    from pysim.cosim import trace_buffer

    # hil_virtual: the run's limits lifted (as benchmarks/bench_hil.py does), since this test is about
    # rows, and a machine stop (up to ~30 ms on a shared VM) must not end it
    loose = {"bench.timing": {"max_consecutive_misses": 10**6, "link_timeout": 0.5},
             "bench.virtual": {"manifold": {"q_u": 0.39269908169872414, "p_u": 0.0, "I": 10.0}, "watchdog_ticks": 255}}
    system = pysim.load(ROOT / "scenarios" / f"{scenario}.toml", stop_time=1.5,
                        overrides=loose if scenario == "hil_virtual" else None)
    reference = Master(system, native=False).run(None)
    monkeypatch.setattr(trace_buffer, "CHUNK_ROWS", chunk_rows)
    monkeypatch.setattr(trace_buffer, "WHOLE_RUN_BYTES", 0)  # else 751 rows would be one chunk
    for use in (False, True):
        flushed: list[int] = []
        trace = Master(system, native=use).run(lambda buf, rows, cols, flushed=flushed: flushed.append(len(buf[:rows])))
        assert trace.status == "completed" and trace.rows == 751
        assert flushed == [501, 751]
        if scenario == "hil_virtual":
            assert trace.data.shape == reference.data.shape
            assert np.array_equal(trace.data[:, 0], reference.data[:, 0])
        else:
            assert trace.data.tobytes() == reference.data.tobytes()


def test_a_system_of_fmus_only_never_calls_python_per_tick(fmu_dir, monkeypatch):
    """The whole loop is in C: no FMUComponent method runs per tick, the flushes still come every ~1 s."""
    calls = {"do_step": 0}
    original = FMUComponent.do_step

    def counting(self, t, h):
        calls["do_step"] += 1
        return original(self, t, h)

    monkeypatch.setattr(FMUComponent, "do_step", counting)
    system = pysim.load({"simulation": {"step": H, "stop_time": 5.0},
                         "components": {"plant": {"fmu": "${FMU_DIR}/Acrobot.fmu", "start": {"q_u": 1.0}},
                                        "washout": {"fmu": "${FMU_DIR}/WashoutFilter.fmu"}},
                         "connections": [{"from": "plant.q_u", "to": "washout.q_u"},
                                         {"from": "plant.q_a", "to": "washout.q_a"}]})
    flushes: dict[bool, list[int]] = {}
    traces = {}
    for use in (False, True):
        flushes[use] = []
        calls["do_step"] = 0
        traces[use] = Master(system, native=use).run(lambda data, rows, cols, f=flushes[use]: f.append(rows))
        assert calls["do_step"] == (0 if use else 2 * system.n_ticks)
    assert flushes[True] == flushes[False] and len(flushes[True]) == 6  # every 500 ticks, and at the end
    assert traces[True].data.tobytes() == traces[False].data.tobytes()


def test_the_python_loop_is_selected_by_flag_and_the_core_by_default(fmu_dir, monkeypatch):
    system = pysim.load(ROOT / "scenarios" / "fig5_injection.toml")
    assert Master(system).native is True
    monkeypatch.setenv(native.ENV, "0")
    assert Master(system).native is False
    assert Master(system, native=True).native is True  # the argument wins over the environment


def test_asking_for_a_missing_core_says_how_to_build_it(monkeypatch, tmp_path):
    monkeypatch.setattr(native, "_lib", None)
    monkeypatch.setattr(native, "LIB_PATH", tmp_path / "libpysim_core.so")
    assert native.wanted(None) is False  # the fallback: the Python loop
    with pytest.raises(RuntimeError, match=r"python -m pysim.cosim.native build"):
        native.wanted(True)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_trace_files_read_back_exactly(fmu_dir, tmp_path, fmt):
    result = pysim.simulate(pysim.load(ROOT / "scenarios" / "fig5_injection.toml", stop_time=3.0), tmp_path, trace=fmt)
    path = tmp_path / f"trace.{fmt}"
    back = pd.read_csv(path) if fmt == "csv" else pd.read_parquet(path)
    assert list(back.columns) == result.columns
    assert np.array_equal(back.to_numpy(dtype=float), result.data)
    assert not (tmp_path / "trace.parquet.parts").exists()
    assert f"trace.{fmt}" in pysim.folder_status(tmp_path)["files"]


def test_trace_csv_keeps_nan_infinities_signed_zeros_and_extremes(tmp_path):
    from pysim.cosim.trace import TraceWriter

    rng = np.random.default_rng(3)
    data = rng.standard_normal((1000, 4)) * 10.0 ** rng.integers(-300, 300, (1000, 4))
    data[::7, 1] = np.nan
    data[3::11, 2] = np.inf
    data[5::13, 3] = -np.inf
    data[1, :] = [-0.0, 5e-324, 1.7976931348623157e308, 1e-5]
    writer = TraceWriter(tmp_path / "trace.csv", ["time", "a", "b", "c"])
    for upto in (1, 2, 500, 1000):
        writer.flush(data, upto)
    writer.close()
    back = pd.read_csv(tmp_path / "trace.csv").to_numpy(dtype=float)
    assert back.tobytes() == data.tobytes()


def test_no_trace_file_with_trace_none(fmu_dir, tmp_path):
    result = pysim.simulate(pysim.load(ROOT / "scenarios" / "fig5_injection.toml", stop_time=1.0), tmp_path,
                            trace="none")
    assert result.status == "completed" and result.rows == 501
    assert not list(tmp_path.glob("trace*"))
    with pytest.raises(ValueError, match="csv, parquet, none"):
        pysim.simulate(pysim.load(ROOT / "scenarios" / "fig5_injection.toml", stop_time=1.0), trace="feather")


def test_a_failed_run_keeps_its_parquet_rows(c_fmu_dir, tmp_path):
    result = pysim.simulate(crashy(c_fmu_dir, False), tmp_path, trace="parquet")
    assert result.status == "failed"
    back = pd.read_parquet(tmp_path / "trace.parquet")
    assert np.array_equal(back.to_numpy(dtype=float), result.data) and len(back) == result.rows > 10


def test_parquet_parts_of_a_killed_run_read_as_one_table(tmp_path):
    """What a SIGKILL leaves: the flushed parts, each complete, readable together in order."""
    from pysim.cosim.trace import ParquetTraceWriter

    data = np.arange(3000.0).reshape(1000, 3)
    writer = ParquetTraceWriter(tmp_path / "trace.parquet", ["time", "a", "b"])
    for upto in range(100, 1001, 100):
        writer.flush(data, upto)
    back = pd.read_parquet(tmp_path / "trace.parquet.parts")  # close() never ran
    assert np.array_equal(back.to_numpy(), data)
