"""Side-by-side cost of our master (native core and pure-Python loop) and of fmpy's own loop.

Why: this shows what the per-tick overhead is (µs/step) and how much faster than real time
(real-time factor, simulated seconds per wall second) a scenario runs, against
``fmpy.simulate_fmu`` on the same FMU as the reference point, measured in the same run.
Cases (the native core when built, see pysim.cosim.native; "py" = the pure-Python loop):

  (a)  our master on the injection scenario (Acrobot FMU + Python VNHC block)
  (a0) our master on the Acrobot FMU alone (same work as (b))
  (b)  fmpy.simulate_fmu(Acrobot.fmu, step 2 ms, output every 2 ms)
  (f)  the floor: a plain C loop of fmi2SetReal(tau) / fmi2DoStep / fmi2GetReal(outputs) on the Acrobot
       FMU from q_u = 0.3, as (a0) and (b) (benchmarks/floor_loop.c, timed inside the loop, nothing
       recorded)
  (f-c) the bench chain's floor: floor_loop.c on each of its FMUs with the chain's parameters and start
       values and with the inputs the chain gave it tick by tick (from a run of (c-nb)), the three times summed
       (the FMUs' own work, each set/doStep/get once a tick, with no coupling, controller or recording)
  (c)  our master on the three-FMU bench chain (Acrobot + ServoPID + WashoutFilter + Python blocks;
       the scenario's Acrobot by RK6 at 2 ms, ServoPID and WashoutFilter by their exact step)
  (a-py), (a0-py), (c-py): the same with the pure-Python loop (PYSIM_NATIVE=0)
  (c-former), (c-former-py): (c) and (c-py) with the tick's order before feedthrough ordering
         (every output read right after the step, the blocks, every input set at the end): the
         cost of the ordering, in the same run (its numbers differ: it is the older coupling)
  (a-nb)  (a) with native blocks: the controller as generated C called by the native core, no
          Python per tick (controller.generated = true; pysim.cosim.native_block)
  (c-nb)  (c) with native blocks (the controller in setpoint mode)
  (a-nb6) (a-nb) with the Acrobot by the FMU's opt-in 6th-order integrator at one 2 ms step a tick
          (integrator_order = 6; more accurate than the default RK4 at 0.5 ms: benchmarks/bench_accuracy.py)
  (c-nb4) (c-nb) with the Acrobot by the FMU's default, RK4 at 0.5 ms
  (a0-3), (b-3): (a0) and (b) with an FMI 3.0 Co-Simulation Acrobot (``--fmi3 PATH``), beside
         the FMI 2.0 rows
  (me-b)  fmpy.simulate_fmu(Acrobot.fmu, fmi_type="ModelExchange", solver="CVode", rtol 1e-8)
  (me-a0) our master, the Acrobot alone integrated as Model Exchange (CVode, rtol 1e-8)
  (me-a)  our master, the injection scenario with the plant as Model Exchange (CVode restarts at
          every tick: the torque changes)

The cases run round-robin.  Then the recording cost (trace.csv as written now, by pyarrow's CSV
writer and by the former per-value repr), the VNHC controller's step, and the full CLI run of
Fig. 5 (--no-plots, trace.csv written, imports included).  The machine may be shared: each case
runs --repeat times and the MEDIAN is reported (the best in brackets).  Nothing fails on time.

Run: ``python benchmarks/bench_loops.py [--fig5 PATH] [--bench PATH] [--repeat N]``.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

import numpy as np
import typer

from pysim.cosim import feedthrough
from pysim.cosim import native as native_core
from pysim.cosim.master import Master
from pysim.cosim.spec import SystemDescription
from pysim.cosim.system import build_system, default_fmu_dir, load_system
from pysim.cosim.trace import ParquetTraceWriter, TraceWriter

REPO = Path(__file__).resolve().parent.parent

STEP, STOP = 0.002, 30.0
# The Acrobot by the opt-in 6th-order integrator, one 2 ms step a tick (benchmarks/bench_accuracy.py: more
# accurate than the default RK4 at 0.5 ms), as the bench chain's scenario and the Fig. 6 study set it.
RK6 = {"plant.integrator_order": 6.0, "plant.max_internal_step": 2e-3}
RK4 = {"plant.integrator_order": 4.0, "plant.max_internal_step": 0.5e-3}


def alone(fmu: str = "${FMU_DIR}/Acrobot.fmu") -> dict:
    return {"simulation": {"step": STEP, "stop_time": STOP},
            "components": {"plant": {"fmu": fmu, "start": {"q_u": 0.3}}}}


def system_for(path: Path) -> tuple[SystemDescription, str]:
    return load_system(path, stop_time=STOP, step=STEP), str(path.relative_to(REPO) if path.is_relative_to(REPO) else path)


def timings(repeat: int, fn: Callable[[], object]) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def master_run(system: SystemDescription, native: bool) -> Callable[[], None]:
    def once() -> None:
        trace = Master(system, native=native).run(None)
        if trace.exception is not None:
            raise trace.exception

    return once


def former_order(system: SystemDescription) -> feedthrough.TickPlan:
    """The tick's order before feedthrough ordering (the cost baseline of (c-former))."""
    stepped = list(system.stepped)
    return feedthrough.TickPlan(stepped, [("block", b) for b in system.order], stepped)


def master_run_former(system: SystemDescription, native: bool) -> Callable[[], None]:
    run = master_run(system, native)

    def once() -> None:
        ordered, feedthrough.plan = feedthrough.plan, former_order
        try:
            run()
        finally:
            feedthrough.plan = ordered

    return once


def floor_loop(fmu: Path, folder: Path, n: int, start: dict[str, float] | None = None,
               inputs: dict[str, np.ndarray] | None = None) -> Callable[[], float]:
    """benchmarks/floor_loop.c built against fmpy's headers, on ``fmu`` extracted into ``folder``,
    from the ``start`` values the master's row uses and with its ``inputs`` tick by tick (name ->
    the n values set before each step; else 0): a call runs n ticks and returns the loop's own
    wall time (its process start-up is not counted)."""
    from fmpy import extract, read_model_description

    from fmus.build import c_compiler, fmi2_headers

    md = read_model_description(str(fmu))
    unzip = Path(extract(str(fmu), str(folder / "fmu")))
    exe = folder / "floor_loop"
    subprocess.run([c_compiler(), "-O2", "-std=c99", "-I", str(fmi2_headers()), str(REPO / "benchmarks" / "floor_loop.c"),
                    "-o", str(exe), "-ldl"], check=True)
    lib = unzip / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    ins = [v for v in md.modelVariables if v.causality == "input"]
    outs = [str(v.valueReference) for v in md.modelVariables if v.causality == "output"]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    starts = [f"{vr[name]}={value!r}" for name, value in (start or {}).items()]
    extra = []
    if inputs:
        path = folder / "inputs.bin"
        np.ascontiguousarray(np.column_stack([inputs[v.name][:n] for v in ins]), dtype=np.float64).tofile(path)
        extra = [f"@{path}"]
    cmd = [str(exe), str(lib), md.guid, (unzip / "resources").as_uri(), str(n), str(STEP),
           ",".join(str(v.valueReference) for v in ins), *outs, *starts, *extra]
    return lambda: float(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def repr_flush(data: np.ndarray, path: Path) -> None:
    """The former trace.csv formatter (per-value repr), kept here as the recording baseline."""
    with open(path, "wb") as fh:
        for a in range(0, len(data), 500):
            fh.write("".join(",".join(map(repr, row)) + "\n" for row in data[a:a + 500].tolist()).encode())


def pyarrow_flush(data: np.ndarray, columns: list[str], path: Path) -> None:
    """pyarrow's CSV writer (exact too), the alternative measured against orjson's formatting."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    opts = pacsv.WriteOptions(include_header=False)
    with open(path, "wb") as fh:
        for a in range(0, len(data), 500):
            cols = np.ascontiguousarray(data[a:a + 500].T)
            batch = pa.RecordBatch.from_arrays([pa.Array.from_buffers(pa.float64(), cols.shape[1], [None, pa.py_buffer(c)])
                                                for c in cols], names=columns)
            sink = pa.BufferOutputStream()
            pacsv.write_csv(batch, sink, opts)
            fh.write(sink.getvalue())


def writer_flush(kind: type, data: np.ndarray, columns: list[str], path: Path) -> None:
    writer = kind(path, columns)
    for a in range(500, len(data) + 500, 500):
        writer.flush(data, min(a, len(data)))
    writer.close()


def main(
    fig5: Annotated[Path, typer.Option(help="Scenario for case (a).")] = REPO / "scenarios/fig5_injection.toml",
    bench: Annotated[Path, typer.Option(help="Scenario for case (c).")] = REPO / "scenarios/bench_servo.toml",
    repeat: Annotated[int, typer.Option(help="Runs per case; the median is reported.")] = 5,
    fmi3: Annotated[Path | None, typer.Option(help="An FMI 3.0 Co-Simulation Acrobot for cases (a0-3), (b-3) "
                                              "[default: the exporter's, build/fmus/fmi3/Acrobot.fmu, if built]")] = None,
) -> None:
    """Print µs/step, ratio to fmpy and real-time factor (30 s at 2 ms = 15,000 steps)."""
    from fmpy import simulate_fmu

    fmu = default_fmu_dir() / "Acrobot.fmu"
    if not fmu.is_file():
        raise SystemExit(f"{fmu} not found: build the FMUs first (python -m fmus build)")
    if fmi3 is None and (default_fmu_dir() / "fmi3" / "Acrobot.fmu").is_file():
        fmi3 = default_fmu_dir() / "fmi3" / "Acrobot.fmu"
    native = native_core.library() is not None
    n = round(STOP / STEP)
    sys_a, label_a = system_for(fig5)
    sys_c, label_c = system_for(bench)
    sys_a0 = build_system(alone(), REPO)
    loop = "native" if native else "Python (core not built)"
    cases: list[tuple[str, str, Callable[[], object]]] = [
        (f"(a)  {loop}, injection scenario", label_a, master_run(sys_a, native)),
        (f"(a0) {loop}, Acrobot FMU alone", "no blocks", master_run(sys_a0, native)),
        ("(b)  fmpy.simulate_fmu, Acrobot", "output_interval 2 ms",
         lambda: simulate_fmu(str(fmu), step_size=STEP, stop_time=STOP, output_interval=STEP, start_values={"q_u": 0.3})),
        (f"(c)  {loop}, 3-FMU bench chain", label_c, master_run(sys_c, native)),
        ("(a-py)  Python loop, injection", label_a, master_run(sys_a, False)),
        ("(a0-py) Python loop, Acrobot alone", "no blocks", master_run(sys_a0, False)),
        ("(c-py)  Python loop, 3-FMU chain", label_c, master_run(sys_c, False)),
        (f"(c-former) {loop}, chain, former order", label_c, master_run_former(sys_c, native)),
        ("(c-former-py) Python, chain, former order", label_c, master_run_former(sys_c, False)),
    ]
    if fmi3 is not None:
        sys_3 = build_system(alone(str(fmi3.resolve())), REPO)
        cases += [(f"(a0-3) {loop}, FMI 3.0 Acrobot alone", fmi3.name, master_run(sys_3, native)),
                  ("(b-3)  fmpy.simulate_fmu, FMI 3.0 Acrobot", "output_interval 2 ms",
                   lambda: simulate_fmu(str(fmi3), step_size=STEP, stop_time=STOP, output_interval=STEP,
                                        start_values={"q_u": 0.3}))]
    as_me = alone()
    as_me["components"]["plant"]["interface"] = "ModelExchange"
    me_a0 = build_system(as_me, REPO)
    cases += [
        ("(me-b)  fmpy.simulate_fmu, ME CVode", "rtol 1e-8, output 2 ms",
         lambda: simulate_fmu(str(fmu), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-8, stop_time=STOP,
                              output_interval=STEP, start_values={"q_u": 0.3})),
        (f"(me-a0) {loop}, Acrobot alone as ME", "CVode rtol 1e-8", master_run(me_a0, native)),
        (f"(me-a)  {loop}, injection, plant as ME", label_a,
         master_run(load_system(fig5, {"plant.interface": "ModelExchange"}, STEP, STOP), native)),
    ]
    if "controller" in sys_a.blocks and "controller" in sys_c.blocks:
        sys_a_nb = load_system(fig5, {"controller.generated": True}, STEP, STOP)
        sys_c_nb = load_system(bench, {"controller.generated": True}, STEP, STOP)
        sys_a_nb6 = load_system(fig5, {"controller.generated": True, **RK6}, STEP, STOP)
        sys_c_nb4 = load_system(bench, {"controller.generated": True, **RK4}, STEP, STOP)
        cases[4:4] = [(f"(a-nb) {loop}, injection, native blocks", label_a, master_run(sys_a_nb, native)),
                      (f"(c-nb) {loop}, 3-FMU chain, native blocks", label_c, master_run(sys_c_nb, native)),
                      (f"(a-nb6) {loop}, injection, nb, RK6", f"{label_a}, RK6 2 ms", master_run(sys_a_nb6, native)),
                      (f"(c-nb4) {loop}, 3-FMU chain, nb, RK4", f"{label_c}, Acrobot RK4 0.5 ms",
                       master_run(sys_c_nb4, native))]
    tmp_floor = tempfile.TemporaryDirectory()
    floor_fn, floor_walls = floor_loop(fmu, Path(tmp_floor.name), n, {"q_u": 0.3}), []  # as (a0) and (b)
    floor_name = "(f)  the floor: plain C set/doStep/get"
    cases.insert(3, (floor_name, "Acrobot FMU, floor_loop.c", lambda: floor_walls.append(floor_fn())))
    # The bench chain's floor: each of its FMUs in floor_loop.c, one after the other (their sum),
    # with the inputs the chain gave it (its trace with native blocks: row k is what steps k+1).
    chain_trace = Master(sys_c_nb if "controller" in sys_c.blocks else sys_c).run(None)
    column = {name: chain_trace.data[:, j] for j, name in enumerate(chain_trace.columns)}
    chain_fns = [floor_loop(Path(spec.path), Path(tmp_floor.name) / name, n, {**spec.parameters, **spec.start},
                            {v.name: column[f"{name}.{v.name}"] for v in spec.md.modelVariables if v.causality == "input"})
                 for name, spec in sys_c.fmus.items()]
    chain_floor_name, chain_floor_walls = "(f-c) the chain's floor: its FMUs' loops", []
    cases.insert(4, (chain_floor_name, " + ".join(Path(spec.path).stem for spec in sys_c.fmus.values()),
                     lambda: chain_floor_walls.append(sum(f() for f in chain_fns))))
    # Round-robin, so that the load of the shared machine drifts over all cases alike.
    walls: dict[str, list[float]] = {name: [] for name, _, _ in cases}
    for _ in range(repeat):
        for name, _, fn in cases:
            walls[name] += timings(1, fn)
    walls[floor_name] = floor_walls  # the loop's own time, not its process's
    walls[chain_floor_name] = chain_floor_walls
    tmp_floor.cleanup()
    rows = [(name, label, walls[name]) for name, label, _ in cases if not name.startswith("(me-")]
    me_rows = [(name, label, walls[name]) for name, label, _ in cases if name.startswith("(me-")]
    fmpy_t = walls[cases[2][0]]
    base = statistics.median(fmpy_t)
    print(f"{n} steps of {STEP * 1e3:g} ms ({STOP:g} s simulated), median of {repeat} [best]; "
          f"ratio = wall / fmpy.simulate_fmu's wall in this run")
    print(f"{'case':42s} {'µs/step':>9s} {'[best]':>8s} {'x fmpy':>7s} {'RT factor':>10s} {'wall s':>8s}  system")
    for name, label, walls in rows:
        wall = statistics.median(walls)
        print(f"{name:42s} {wall / n * 1e6:9.2f} {min(walls) / n * 1e6:8.2f} {wall / base:7.2f} {STOP / wall:10.1f} "
              f"{wall:8.3f}  {label}")
    if fmi3 is None:
        print("(no FMI 3.0 rows: build them with python -m fmus build --fmi 2,3, or give --fmi3 PATH)")
    me_base = statistics.median(me_rows[0][2])
    cs_alone = statistics.median(rows[1][2])
    print(f"\nModel Exchange: ratio = wall / fmpy's ME loop's (me-b) in this run; (a0) as Co-Simulation: "
          f"{cs_alone / n * 1e6:.2f} µs/step")
    print(f"{'case':42s} {'µs/step':>9s} {'[best]':>8s} {'x fmpy ME':>9s} {'RT factor':>10s} {'wall s':>8s}  system")
    for name, label, walls_me in me_rows:
        wall = statistics.median(walls_me)
        print(f"{name:42s} {wall / n * 1e6:9.2f} {min(walls_me) / n * 1e6:8.2f} {wall / me_base:9.2f} {STOP / wall:10.1f} "
              f"{wall:8.3f}  {label}")

    trace = Master(sys_a).run(None)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "trace.csv"
        writer_flush(TraceWriter, trace.data[:600], trace.columns, path)  # first calls import: not the cost per step
        pyarrow_flush(trace.data[:600], trace.columns, path)
        writer_flush(ParquetTraceWriter, trace.data[:600], trace.columns, path.with_suffix(".parquet"))
        ours = timings(repeat, lambda: writer_flush(TraceWriter, trace.data, trace.columns, path))
        pq = timings(repeat, lambda: writer_flush(ParquetTraceWriter, trace.data, trace.columns, path.with_suffix(".parquet")))
        arrow = timings(repeat, lambda: pyarrow_flush(trace.data, trace.columns, path))
        old = timings(repeat, lambda: repr_flush(trace.data, path))
    print(f"\nrecording, Fig. 5's {len(trace.columns) - 1} signals, flushed every 500 rows (µs/step, median [best]):")
    print(f"  trace.csv, as written (orjson)    {statistics.median(ours) / n * 1e6:6.2f} [{min(ours) / n * 1e6:.2f}]")
    print(f"  trace.csv by pyarrow's CSV writer {statistics.median(arrow) / n * 1e6:6.2f} [{min(arrow) / n * 1e6:.2f}]")
    print(f"  trace.parquet (parts, joined)     {statistics.median(pq) / n * 1e6:6.2f} [{min(pq) / n * 1e6:.2f}]")
    print(f"  trace.csv, former per-value repr  {statistics.median(old) / n * 1e6:6.2f} [{min(old) / n * 1e6:.2f}]")

    from pysim.acrobot.dynamics import AcrobotParams
    from pysim.acrobot.vnhc import VNHCController

    u, y = np.array([0.1, 0.2, 0.3, -0.4, 10.0]), np.zeros(3)
    print()
    for generated in (False, True):
        ctl = VNHCController(model=AcrobotParams.table_one().as_dict(), generated=generated)
        ctl.reset(0.0, u)
        ctl.step(0.1, u, y)  # the generated one compiles (or loads its cached library) here
        per = [t / 100_000 for t in timeit.repeat(lambda ctl=ctl: ctl.step(0.1, u, y), number=100_000, repeat=repeat)]
        what = "generated C through ctypes" if generated else "Python"
        print(f"VNHC controller step (torque mode, {what:26s}): {statistics.median(per) * 1e6:.2f} µs/call "
              f"[{min(per) * 1e6:.2f}]")

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "pysim", "run", str(fig5), "--out", str(Path(tmp) / "run"), "--no-plots",
               "--overwrite"]
        cli, floor = [], []  # round-robin, as the loops: the machine's speed drifts
        for _ in range(repeat):
            cli += timings(1, lambda: subprocess.run(cmd, cwd=REPO, check=True, capture_output=True))
            floor += timings(1, lambda: subprocess.run([sys.executable, "-c", "import numpy, fmpy"], check=True))
    print(f"full CLI run of {label_a} (--no-plots, trace.csv written, imports included): "
          f"{statistics.median(cli):.3f} s [{min(cli):.3f}]")
    print(f"  the floor: a Python that only imports numpy and fmpy: {statistics.median(floor):.3f} s "
          f"[{min(floor):.3f}]; the CLI run is {statistics.median(cli) / statistics.median(floor):.2f}x that")


if __name__ == "__main__":
    typer.run(main)
