"""Cost of one fmi2DoStep of each FMU, and of the export itself.

Why: the per-step cost of the FMUs bounds every loop built on them. Each FMU is stepped
15,000 times at 2 ms (30 s) twice: through fmpy's FMU2Slave.doStep (the baseline: what a
plain fmpy user pays) and through the raw C function pointer with prebuilt arguments (what
pysim's master pays), side by side. The build time of all models is printed first.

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
from fmpy.fmi2 import FMU2Slave

from fmus.build import build

REPO = Path(__file__).resolve().parent.parent

N, H = 15000, 0.002
START = {"Acrobot": {"q_u": 0.5}, "PointMassAcrobot": {"q_u": 0.5}, "ServoPID": {"q_ref": 0.1},
         "WashoutFilter": {"q_u": 0.1}}


def time_fmu(path: Path, start: dict[str, float]) -> tuple[float, float]:
    """(µs per doStep through fmpy, µs per doStep through the raw pointer)."""
    md = fmpy.read_model_description(path)
    unzip = fmpy.extract(path)
    try:
        vr = {v.name: v.valueReference for v in md.modelVariables}
        results = []
        for raw in (False, True):
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier)
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.setReal([vr[k] for k in start], list(start.values()))
            fmu.exitInitializationMode()
            if raw:
                do_step = fmu.dll.fmi2DoStep
                do_step.argtypes, do_step.restype = None, ctypes.c_int
                comp, h, true = ctypes.c_void_p(fmu.component), ctypes.c_double(H), ctypes.c_int(1)
                times = [ctypes.c_double(k * H) for k in range(N)]
                t0 = time.perf_counter()
                for k in range(N):
                    if do_step(comp, times[k], h, true):
                        raise RuntimeError("fmi2DoStep failed")
                dt = time.perf_counter() - t0
            else:
                t0 = time.perf_counter()
                for k in range(N):
                    fmu.doStep(k * H, H)
                dt = time.perf_counter() - t0
            fmu.terminate()
            fmu.freeInstance()
            results.append(dt / N * 1e6)
        return results[0], results[1]
    finally:
        shutil.rmtree(unzip, ignore_errors=True)


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        built = build(out_dir=Path(tmp))
        total = time.perf_counter() - t0
        print(f"export of {len(built)} models: {total:.2f} s  (" + ", ".join(f"{b.model} {b.seconds:.2f} s" for b in built) + ")")
        print(f"\n{N} steps of {H * 1e3:g} ms, RK4 with 4 sub-steps inside each FMU")
        print(f"{'FMU':<18} {'fmpy doStep µs':>15} {'raw doStep µs':>14}")
        for b in built:
            via_fmpy, raw = time_fmu(b.path, START[b.model])
            print(f"{b.model:<18} {via_fmpy:>15.2f} {raw:>14.2f}")


if __name__ == "__main__":
    main()
