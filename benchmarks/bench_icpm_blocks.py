"""Per-tick cost of the VHC/ICPM Python blocks, this tree against a baseline commit, in the same run.

Why a baseline commit rather than a stored number: the machine is shared and noisy, so both sides are
timed back to back. The baseline's ``pysim/`` and ``scenarios/`` are extracted with ``git archive`` into a
temporary directory and run in a subprocess (FMUs from this tree's build/fmus via $PYSIM_FMU_DIR), so the
same short scenario runs on both codes. Each block's ``step`` is wrapped with a perf_counter, giving
us/tick per block; the whole run's wall time is printed too.

Run: ``python benchmarks/bench_icpm_blocks.py [--baseline REV] [--repeat N]``
(default baseline: eef2adb, the commit before the scalar rewrite).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
# (scenario, stop time): a few crossings each, so impulses (the high-gain branch) are in the mix
CASES = {"cart-pendulum": ("scenarios/icpm_cart_pendulum.toml", 4.0),
         "tiptoebot": ("scenarios/icpm_tiptoebot.toml", 0.6)}


def worker(root: Path, repeat: int) -> dict:
    """Runs inside the subprocess whose sys.path starts at ``root``."""
    import pysim
    from pysim.cosim.spec import ClassSpec  # noqa: F401  (the engine is importable)

    out: dict = {"pysim": pysim.__file__}
    for case, (scenario, stop) in CASES.items():
        best: dict | None = None
        for _ in range(repeat):
            system = pysim.load(root / scenario, {}, stop_time=stop)
            costs: dict[str, list[float]] = {}
            for spec in system.blocks.values():
                cls = spec.cls
                if "_bench_wrapped" in cls.__dict__:
                    continue
                orig = cls.step
                acc = costs.setdefault(cls.__name__, [0.0, 0])

                def timed(self, t, u, y, _orig=orig, _acc=acc):
                    t0 = time.perf_counter()
                    _orig(self, t, u, y)
                    _acc[0] += time.perf_counter() - t0
                    _acc[1] += 1

                cls.step = timed
                cls._bench_wrapped = orig
            t0 = time.perf_counter()
            result = pysim.simulate(system)
            wall = time.perf_counter() - t0
            for spec in system.blocks.values():
                if "_bench_wrapped" in spec.cls.__dict__:
                    spec.cls.step = spec.cls._bench_wrapped
                    del spec.cls._bench_wrapped
            row = {"wall_s": wall, "status": result.status,
                   "e_last": (result.summary or {}).get("e_norm_per_crossing", [None])[-1],
                   **{k: 1e6 * v[0] / max(v[1], 1) for k, v in costs.items()},
                   "ticks": max(v[1] for v in costs.values())}
            if best is None or row["wall_s"] < best["wall_s"]:
                best = row
        out[case] = best
    return out


def run_side(root: Path, repeat: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root), "PYSIM_FMU_DIR": str(REPO / "build" / "fmus")}
    code = (f"import sys, json; sys.path.insert(0, {str(root)!r}); sys.path.insert(0, {str(REPO / 'benchmarks')!r});"
            f"import bench_icpm_blocks as b; from pathlib import Path;"
            f"print(json.dumps(b.worker(Path({str(root)!r}), {repeat})))")
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=root)
    if proc.returncode != 0:
        raise SystemExit(f"benchmark worker failed in {root}:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def extract(rev: str, into: Path) -> Path:
    archive = into / "base.tar"
    subprocess.run(["git", "-C", str(REPO), "archive", "-o", str(archive), rev, "pysim", "scenarios"], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "base", filter="data")
    return into / "base"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="eef2adb", help="git revision to compare with (default: eef2adb)")
    ap.add_argument("--repeat", type=int, default=2, help="runs per side; the fastest is kept (default 2)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = run_side(extract(args.baseline, Path(tmp)), args.repeat)
        now = run_side(REPO, args.repeat)
    print(f"ICPM blocks, us per tick (best of {args.repeat}; shared machine, noisy)")
    print(f"{'case':14s} {'block':22s} {args.baseline:>12s} {'this tree':>12s} {'speed-up':>9s}")
    for case in CASES:
        b, n = base[case], now[case]
        for k in [k for k in n if k not in ("wall_s", "status", "e_last", "ticks")]:
            print(f"{case:14s} {k:22s} {b.get(k, float('nan')):12.1f} {n[k]:12.1f} {b.get(k, float('nan')) / n[k]:8.1f}x")
        print(f"{case:14s} {'whole run [s]':22s} {b['wall_s']:12.2f} {n['wall_s']:12.2f} {b['wall_s'] / n['wall_s']:8.1f}x"
              f"   ({n['ticks']} ticks; last ||e||: {b['e_last']:.6g} vs {n['e_last']:.6g})")


if __name__ == "__main__":
    main()
