"""The acrobot's ``[analysis] processor``: summary.json metrics and the paper-style phase portrait.

Why a class in the acrobot package: the engine hands any processor the run's signals (see
pysim.cosim.processors); what a rotation onset or the E_pi level set is belongs to the acrobot.
The regulation target drawn on the portrait comes from a block named in the settings
(``target = "supervisor"``), so nothing guesses parameter names.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pysim.acrobot.summary import summarize
from pysim.cosim.processors import RunData

TARGET_KEYS = ("q_des", "p_des")


class VNHCAnalysis:
    """Summary and phase portrait of a VNHC acrobot run (torque, servo or HIL alike)."""

    signals_required: tuple[str, ...] = ("q_u", "q_a", "p_u")
    signals_optional: tuple[str, ...] = ("tau",)

    def __init__(self, target: str | None = None, n_last: int = 5) -> None:
        self.target = target
        self.n_last = int(n_last)

    def summarize(self, run: RunData) -> dict[str, Any]:
        s = run.signals
        return summarize(run.t, s["q_u"], s["q_a"], s["p_u"], s.get("tau"), run.parameters,
                         decisions=run.events, n_last=self.n_last)

    def _target(self, run: RunData) -> dict[str, float] | None:
        """The supervisor's regulation target (q_des or p_des, and delta) for the portrait."""
        if self.target is None:
            return None
        block = run.system.blocks.get(self.target)
        if block is None:
            raise KeyError(f"[analysis] target = '{self.target}' is not a block; blocks: {', '.join(run.system.blocks)}")
        key = next((k for k in TARGET_KEYS if k in block.parameters), None)
        if key is None or "delta" not in block.parameters:
            raise KeyError(f"[analysis] target block '{self.target}' has no {' or '.join(TARGET_KEYS)} and delta")
        return {key: float(block.parameters[key]), "delta": float(block.parameters["delta"])}

    def plot(self, run: RunData, out_dir: Path, title: str) -> list[Path]:
        # Imported here: matplotlib costs ~0.3 s of import, which a --no-plots run never pays (measured).
        from pysim.acrobot.plots import phase_portrait

        path = Path(out_dir) / "phase_portrait.png"
        phase_portrait(path, run.t, run.signals["q_u"], run.signals["p_u"], run.parameters,
                       decisions=run.events, target=self._target(run), title=title)
        return [path]
