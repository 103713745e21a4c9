"""The ICPM runs' [analysis] processor: ||e(k)|| per crossing, the fitted convergence rate, the VHC error.

Written to the processor contract of the engine (``summarize(run)``, optional ``plot``): the run's
crossings come from the ICPM block's events (its interpolated section states), so the summary
reports the same e(k) the controller fed back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def convergence_rate(e_norm: list[float], floor: float = 1e-9) -> float | None:
    """Least-squares factor r in ||e(k)|| ~ c r^k, over the crossings before ||e|| reaches its minimum.

    Why stop at the minimum: once the error sits at the discretization floor (the sampled VHC and
    the impulse's finite duration perturb every orbit a little) it no longer decays, and fitting the
    floor would make a fast controller look slow.
    """
    e = np.asarray(e_norm, dtype=float)
    if e.size < 2:
        return None
    stop = int(np.argmin(e)) + 1
    e = e[:stop]
    e = e[e > floor]
    if e.size < 2:
        return None
    k = np.arange(e.size)
    slope = np.polyfit(k, np.log(e), 1)[0]
    return float(np.exp(slope))


def desired_orbit(run, block: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(q2, dq2) of the VHC orbit through z*, or None when the run has no VHC block to take it from.

    Why from the blocks and not from the trace: the orbit the controller aims at is the continuous
    VHC closed loop through z* (the ICPM block's setting), integrated with the VHC block's own
    constraint and gains and the plant parameters of this run (scipy, no FMU), so a run that never
    reaches it still shows where it should be.
    """
    from .continuous import ContinuousMap
    from .impulse import ICPMImpulse
    from .vhc import VHCController

    blocks = getattr(getattr(run, "system", None), "blocks", {}) or {}
    icpm = blocks.get(block)
    vhcs = [s for s in blocks.values() if isinstance(s.cls, type) and issubclass(s.cls, VHCController)]
    if icpm is None or not issubclass(icpm.cls, ICPMImpulse) or len(vhcs) != 1:
        return None
    spec = vhcs[0]
    model = {k: run.parameters[k] for k in spec.cls.model_parameters if k in run.parameters}
    ctrl = spec.cls(**{k: v for k, v in spec.parameters.items() if k != "model"}, model=model)
    level = float(icpm.parameters.get("level", 0.0))
    _, y = ContinuousMap(ctrl, level=level).orbit(np.asarray(icpm.parameters["z_star"], dtype=float))
    n = ctrl.n
    return y[n - 1], y[2 * n - 1]


class ICPMAnalysis:
    signals_required: tuple[str, ...] = ("q2",)
    signals_optional: tuple[str, ...] = ("dq2", "rho", "rho1", "rho2", "u")

    def __init__(self, block: str = "icpm", settle_fraction: float = 0.2) -> None:
        self.block = block
        self.settle_fraction = float(settle_fraction)

    def _events(self, run) -> tuple[list[dict], list[dict]]:
        mine = [e for e in run.events if e.get("block", self.block) == self.block]
        return ([e for e in mine if e.get("event") == "crossing"], [e for e in mine if e.get("event") == "impulse_done"])

    def summarize(self, run) -> dict[str, Any]:
        crossings, impulses = self._events(run)
        e_norm = [float(c["e_norm"]) for c in crossings]
        out: dict[str, Any] = {
            "crossings": len(crossings),
            "t_crossings": [float(c["t"]) for c in crossings],
            "e_norm_per_crossing": e_norm,
            "e_norm_final": e_norm[-1] if e_norm else None,  # a scalar for batch tables
            "convergence_rate": convergence_rate(e_norm),
            "e_reduction": (e_norm[-1] / e_norm[0]) if len(e_norm) >= 2 and e_norm[0] > 0 else None,
        }
        if e_norm:
            target = e_norm[0] / 100.0
            out["crossings_to_100x"] = next((i for i, v in enumerate(e_norm) if v <= target), None)
        rho_keys = [k for k in ("rho", "rho1", "rho2") if k in run.signals]
        if rho_keys:
            rho = np.vstack([run.signals[k] for k in rho_keys])
            tail = run.t >= run.t[-1] * (1.0 - self.settle_fraction)
            out["rho"] = {"max_abs": float(np.max(np.abs(rho))), "final_max_abs": float(np.max(np.abs(rho[:, tail]))),
                          "rms": float(np.sqrt(np.mean(rho ** 2)))}
        if impulses:
            ratios = []
            for imp in impulses:
                want = np.linalg.norm(imp["dq1_jump_desired"])
                if want > 0:
                    ratios.append(float(np.linalg.norm(imp["dq1_jump_achieved"]) / want))
            out["impulses"] = {
                "count": len(impulses),
                "jump_achieved_over_desired": ratios,
                "mean_duration": float(np.mean([i["duration"] for i in impulses])),
                "max_duration_hits": sum(1 for i in impulses if i["reason"] == "max_duration"),
            }
        if "u" in run.signals:
            out["u_max_abs"] = float(np.max(np.abs(run.signals["u"])))
        return out

    def plot(self, run, out_dir: Path, title: str) -> list[Path]:
        """Phase portrait of the passive joint, rho(t) and ||e(k)|| (the paper's Figs. 3, 4 and 7)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        crossings, _ = self._events(run)
        fig, axes = plt.subplots(1, 3, figsize=(14, 4))
        if "dq2" in run.signals:
            axes[0].plot(run.signals["q2"], run.signals["dq2"], lw=0.7, label="run")
            orbit = desired_orbit(run, self.block)
            if orbit is not None:
                axes[0].plot(*orbit, "k--", lw=1.2, label="desired orbit (VHC through z*)")
            axes[0].legend(fontsize=8)
            axes[0].set_xlabel("passive angle [rad]")
            axes[0].set_ylabel("passive velocity [rad/s]")
            axes[0].set_title("phase portrait")
        for k in ("rho", "rho1", "rho2"):
            if k in run.signals:
                axes[1].plot(run.t, run.signals[k], label=k, lw=0.8)
        axes[1].set_xlabel("t [s]")
        axes[1].set_title("VHC error")
        axes[1].legend()
        if crossings:
            axes[2].semilogy([c["k"] for c in crossings], [c["e_norm"] for c in crossings], "o-")
        axes[2].set_xlabel("crossing k")
        axes[2].set_title("||e(k)||")
        fig.suptitle(title)
        fig.tight_layout()
        path = Path(out_dir) / "icpm.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return [path]
