"""Cost of one fmi2DoStep of each FMU, of the Acrobot's fmi3DoStep beside it, and of the export itself.

Why: the per-step cost of the FMUs bounds every loop built on them. Each FMU is stepped
15,000 times at 2 ms (30 s) twice: through fmpy's doStep (the baseline: what a plain fmpy user
pays) and through the raw C function pointer with prebuilt arguments (what pysim's master
pays), side by side. The FMI 3.0 Acrobot, built in the same run from the same generated C, is
timed the same two ways beside its FMI 2.0 twin: the layers share core.c, so the difference is
the FMI 3.0 calling convention alone. The build time of all models is printed first.

Run: ``python benchmarks/bench_fmus.py``.
"""

from __future__ import annotations

import ctypes
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

import fmpy
import typer
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmus.build import build

REPO = Path(__file__).resolve().parent.parent

N, H = 15000, 0.002
REPEATS = 3  # each figure is the best of this many runs: the machine is shared, and noise only adds time
START = {"Acrobot": {"q_u": 0.5}, "PointMassAcrobot": {"q_u": 0.5}, "ServoPID": {"q_ref": 0.1},
         "WashoutFilter": {"q_u": 0.1}}


def _open(md, unzip: str, start: dict[str, float]):
    """An initialized slave in step mode, FMI 2.0 or 3.0 as the FMU is, with the start values set."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if md.fmiVersion == "2.0":
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr[k] for k in start], list(start.values()))
    else:
        fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier)
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=0.0)
        fmu.setFloat64([vr[k] for k in start], list(start.values()))
    fmu.exitInitializationMode()
    return fmu


def _raw_steps(fmu, fmi3: bool) -> float:
    """Seconds for N steps through the C pointer, arguments built beforehand."""
    comp, h, true = ctypes.c_void_p(fmu.component), ctypes.c_double(H), ctypes.c_int(1)
    times = [ctypes.c_double(k * H) for k in range(N)]
    if fmi3:
        do_step = fmu.dll.fmi3DoStep
        event, terminate, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
        out = (ctypes.byref(event), ctypes.byref(terminate), ctypes.byref(early), ctypes.byref(last))
        do_step.argtypes, do_step.restype = None, ctypes.c_int
        t0 = time.perf_counter()
        for k in range(N):
            if do_step(comp, times[k], h, true, *out):
                raise RuntimeError("fmi3DoStep failed")
        return time.perf_counter() - t0
    do_step = fmu.dll.fmi2DoStep
    do_step.argtypes, do_step.restype = None, ctypes.c_int
    t0 = time.perf_counter()
    for k in range(N):
        if do_step(comp, times[k], h, true):
            raise RuntimeError("fmi2DoStep failed")
    return time.perf_counter() - t0


def time_fmu(path: Path, start: dict[str, float]) -> tuple[float, float]:
    """(µs per doStep through fmpy, µs per doStep through the raw pointer), each the best of REPEATS runs."""
    md = fmpy.read_model_description(path)
    unzip = fmpy.extract(path)
    try:
        best = [float("inf"), float("inf")]
        for _ in range(REPEATS):
            for i, raw in enumerate((False, True)):
                fmu = _open(md, unzip, start)
                if raw:
                    dt = _raw_steps(fmu, md.fmiVersion != "2.0")
                else:
                    t0 = time.perf_counter()
                    for k in range(N):
                        fmu.doStep(k * H, H)
                    dt = time.perf_counter() - t0
                fmu.terminate()
                fmu.freeInstance()
                best[i] = min(best[i], dt / N * 1e6)
        return best[0], best[1]
    finally:
        shutil.rmtree(unzip, ignore_errors=True)


def main() -> None:
    """Export every model as FMI 2.0 and 3.0 and time one doStep of each, through fmpy and raw."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        built = build(out_dir=Path(tmp), fmi_versions=(2, 3))
        total = time.perf_counter() - t0
        fmi2 = [b for b in built if b.fmi_version == 2]
        print(f"export of {len(fmi2)} models as FMI 2.0 and 3.0: {total:.2f} s  ("
              + ", ".join(f"{b.model} {b.seconds:.2f} s" for b in fmi2) + " for FMI 2.0)")
        print(f"\n{N} steps of {H * 1e3:g} ms, RK4 with 4 sub-steps inside each FMU, best of {REPEATS} runs")
        print(f"{'FMU':<24} {'fmpy doStep µs':>15} {'raw doStep µs':>14}")
        for b in fmi2:
            via_fmpy, raw = time_fmu(b.path, START.get(b.model, {}))
            print(f"{b.model:<24} {via_fmpy:>15.2f} {raw:>14.2f}")
        # The two versions take turns, so a burst of load on the shared machine hits both alike.
        acrobot = {b.fmi_version: b.path for b in built if b.model == "Acrobot"}
        best = {v: (float("inf"), float("inf")) for v in acrobot}
        for _ in range(2):
            for v, path in acrobot.items():
                best[v] = tuple(map(min, best[v], time_fmu(path, START["Acrobot"])))
        print("\nAcrobot, FMI 3.0 beside FMI 2.0 (same generated C, same core.c; fmpy's FMU3Slave.doStep")
        print("builds four output arguments per call, the raw pointer is given them once)")
        print(f"{'function':<24} {'fmpy doStep µs':>15} {'raw doStep µs':>14}")
        for v, (via_fmpy, raw) in best.items():
            print(f"{f'fmi{v}DoStep':<24} {via_fmpy:>15.2f} {raw:>14.2f}")


if __name__ == "__main__":
    typer.run(main)
