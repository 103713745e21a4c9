"""Per-tick cost of the VHC/ICPM Python blocks, their plain-float algebra against the same blocks with
numpy's, in the same run.

Why this baseline: pysim.icpm.plant does the per-tick 2x2 and 3x3 linear algebra (eq. 3's partition,
the inverses, matrix-vector products) on plain floats and in closed form, because a numpy call costs
~1 us of overhead for a few nanoseconds of arithmetic (its module docstring). The question a
maintainer asks of that code is what it buys over the obvious formulation, so the baseline is the
obvious formulation: the same blocks, the same scenario, with ``partition``, ``small_inverse`` and
``mat_vec`` replaced by numpy (``np.linalg.inv``, ``@``), as the blocks were written before the rewrite.
It lives here, in the same tree, so no old commit is needed (a shallow clone runs it). Both sides
compute the same control, so both runs end at the same ||e|| (printed): numpy's dense inverse is also
an independent check of the closed forms. The machine is shared and noisy, so the sides alternate,
``--repeat`` times each, and the fastest run of each is kept. Each block's ``step`` is wrapped with a
perf_counter, giving us/tick per block; the whole run's wall time is printed too.

Run: ``python benchmarks/bench_icpm_blocks.py [--repeat N]`` (FMUs from build/fmus or $PYSIM_FMU_DIR).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.setdefault("PYSIM_FMU_DIR", str(REPO / "build" / "fmus"))

import pysim  # noqa: E402
from pysim.icpm import impulse, vhc  # noqa: E402
from pysim.icpm.plant import Partition  # noqa: E402

# (scenario, stop time): a few crossings each, so impulses (the high-gain branch) are in the mix
CASES = {"cart-pendulum": ("scenarios/icpm_cart_pendulum.toml", 4.0),
         "tiptoebot": ("scenarios/icpm_tiptoebot.toml", 0.6)}
SIDES = ("numpy algebra", "this tree")


def numpy_partition(M, h) -> Partition:
    """Eq. (3) by numpy: B = (M11 - M12 M12'/M22)^-1 and the rest as pysim.icpm.plant.partition."""
    M, h = np.asarray(M, dtype=float), np.asarray(h, dtype=float)
    m = len(M) - 1
    M12, M22, h2 = M[:m, m], M[m, m], h[m]
    B = np.linalg.inv(M[:m, :m] - np.outer(M12, M12) / M22)
    A = B @ (M12 * h2 - h[:m] * M22) / M22
    return Partition(A.tolist(), B.tolist(), float(-(M12 @ A + h2) / M22), (-(M12 @ B) / M22).tolist(), M.tolist())


def numpy_inverse(a) -> list[list[float]]:
    return np.linalg.inv(np.asarray(a, dtype=float)).tolist()


def numpy_mat_vec(a, x) -> list[float]:
    return (np.asarray(a, dtype=float) @ np.asarray(x, dtype=float)).tolist()


@contextlib.contextmanager
def algebra(side: str) -> Iterator[None]:
    """The blocks' per-tick algebra for ``side``: numpy's functions patched into the block modules
    (the names they imported), or the tree's own, left as they are."""
    if side == "this tree":
        yield
        return
    replaced = {"partition": numpy_partition, "small_inverse": numpy_inverse, "mat_vec": numpy_mat_vec}
    saved = [(mod, name, getattr(mod, name)) for mod in (vhc, impulse) for name in replaced]
    try:
        for mod, name, _ in saved:
            setattr(mod, name, replaced[name])
        yield
    finally:
        for mod, name, original in saved:
            setattr(mod, name, original)


def run_once(scenario: str, stop: float) -> dict:
    """One run with each block's ``step`` timed: wall time, status, the last ||e||, us/tick per block."""
    system = pysim.load(REPO / scenario, {}, stop_time=stop)
    costs: dict[str, list[float]] = {}
    wrapped = []
    for spec in system.blocks.values():
        cls = spec.cls
        if any(c is cls for c, _ in wrapped):
            continue
        orig = cls.step
        acc = costs.setdefault(cls.__name__, [0.0, 0])

        def timed(self, t, u, y, _orig=orig, _acc=acc):
            t0 = time.perf_counter()
            _orig(self, t, u, y)
            _acc[0] += time.perf_counter() - t0
            _acc[1] += 1

        cls.step = timed
        wrapped.append((cls, orig))
    try:
        t0 = time.perf_counter()
        result = pysim.simulate(system)
        wall = time.perf_counter() - t0
    finally:
        for cls, orig in wrapped:
            cls.step = orig
    return {"wall_s": wall, "status": result.status,
            "e_last": (result.summary or {}).get("e_norm_per_crossing", [None])[-1],
            "blocks": {k: 1e6 * v[0] / max(v[1], 1) for k, v in costs.items()},
            "ticks": max(v[1] for v in costs.values())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="runs per side; the fastest is kept (default 2)")
    args = ap.parse_args()
    best: dict[tuple[str, str], dict] = {}
    for _ in range(args.repeat):
        for case, (scenario, stop) in CASES.items():
            for side in SIDES:  # alternating, so that a busy spell of the machine falls on both
                with algebra(side):
                    row = run_once(scenario, stop)
                if row["status"] != "completed":
                    raise SystemExit(f"{case} ({side}): the run ended {row['status']}")
                if (case, side) not in best or row["wall_s"] < best[case, side]["wall_s"]:
                    best[case, side] = row
    print(f"ICPM blocks, us per tick (best of {args.repeat}; shared machine, noisy)")
    print(f"{'case':14s} {'block':22s} {SIDES[0]:>14s} {SIDES[1]:>12s} {'speed-up':>9s}")
    for case in CASES:
        b, n = best[case, SIDES[0]], best[case, SIDES[1]]
        for k, us in n["blocks"].items():
            print(f"{case:14s} {k:22s} {b['blocks'][k]:14.1f} {us:12.1f} {b['blocks'][k] / us:8.1f}x")
        print(f"{case:14s} {'whole run [s]':22s} {b['wall_s']:14.2f} {n['wall_s']:12.2f} {b['wall_s'] / n['wall_s']:8.1f}x"
              f"   ({n['ticks']} ticks; last ||e||: {b['e_last']:.6g} vs {n['e_last']:.6g})")


if __name__ == "__main__":
    main()
