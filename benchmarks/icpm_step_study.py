"""How the ICPM degrades as the communication step h grows toward mu (cart-pendulum, mu = 5 ms).

Why a study and not a test: it measures, it does not assert. The same K (scenarios/icpm_cart_pendulum.gains.json)
and the paper's Sec. 4.3 start are run for 20 s at each h; per h it prints the fraction of the desired
velocity jump B K e(k) that the sampled high-gain law delivered (first impulse, and the mean of the rest),
the impulse duration, ||e(k)|| after 5 crossings, the error floor (median of the last 5 crossings), the fitted
convergence rate and the largest force. Run: ``python benchmarks/icpm_step_study.py [h ...]``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the repo's packages, run as a script

import pysim

REPO = Path(__file__).resolve().parent.parent

SCENARIO = REPO / "scenarios" / "icpm_cart_pendulum.toml"
MU = 0.005
STEPS = [1e-4, 2.5e-4, 5e-4, 1e-3, 2e-3, 2.5e-3, 4e-3, 5e-3]


def study(h: float) -> dict:
    result = pysim.simulate(pysim.load(SCENARIO, {}, step=h, stop_time=20.0))
    s = result.summary or {}
    e = s.get("e_norm_per_crossing", [])
    ratios = s.get("impulses", {}).get("jump_achieved_over_desired", [])
    return {
        "h": h, "status": result.status,
        "jump_first": ratios[0] if ratios else float("nan"),
        "jump_rest": float(np.mean(ratios[1:])) if len(ratios) > 1 else float("nan"),
        "duration_ms": 1e3 * s.get("impulses", {}).get("mean_duration", float("nan")),
        "e5": e[5] if len(e) > 5 else float("nan"),
        "floor": float(np.median(e[-5:])) if len(e) >= 5 else float("nan"),
        "rate": s.get("convergence_rate") or float("nan"),
        "u_max": s.get("u_max_abs", float("nan")),
        "crossings": len(e),
    }


def main(steps: Annotated[list[float] | None, typer.Argument(help="Communication steps h [s]; default: "
                                                                  + " ".join(map(str, STEPS)))] = None) -> None:
    """Run the cart-pendulum's ICPM for 20 s at each h and print how it degrades as h nears mu."""
    steps = steps or STEPS
    print(f"{'h [ms]':>7} {'h/mu':>5} {'jump k=1':>9} {'jump k>1':>9} {'dur [ms]':>9} {'||e(5)||':>9} "
          f"{'floor':>9} {'rate':>6} {'|u|max':>8} {'n':>3}  status")
    for h in steps:
        r = study(h)
        print(f"{1e3 * h:7.3f} {h / MU:5.2f} {r['jump_first']:9.4f} {r['jump_rest']:9.4f} {r['duration_ms']:9.2f} "
              f"{r['e5']:9.3g} {r['floor']:9.3g} {r['rate']:6.3f} {r['u_max']:8.1f} {r['crossings']:3d}  {r['status']}")


if __name__ == "__main__":
    typer.run(main)
