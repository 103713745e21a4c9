"""``port = "virtual"``: a virtual bench child process for the duration of one run.

Why a child process per run (and not one long-lived bench): each run then starts from the same
device state (boot, plant held at its start until ARM), so two runs of one system file see the
same bench; the child is stopped in the component's close(), on every exit path.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

from hil.virtual_bench.spawn import BenchProcess, spawn


def start_values(options: dict[str, Any], model: dict[str, float]) -> dict[str, Any]:
    """The CLI options of the virtual bench; ``manifold = {q_u, p_u, I}`` becomes the plant's start
    (q_u, q_a, dq_u, dq_a) on the VNHC constraint manifold of the virtual plant, as
    ``[initial] provider = ManifoldStart`` does for the co-simulated plant."""
    out = {k: v for k, v in options.items() if k != "manifold"}
    m = options.get("manifold")
    if m is not None:
        from pysim.acrobot.manifold import on_manifold

        out.update(on_manifold(model, float(m["q_u"]), float(m["p_u"]), float(m["I"])))
    return out


class VirtualBench:
    """The child, its pty path and its log (copied into the run folder at the end)."""

    def __init__(self, options: dict[str, Any], model: dict[str, float]) -> None:
        self._dir = Path(tempfile.mkdtemp(prefix="hil_bridge_"))
        self.log_path = self._dir / "virtual_bench.log"
        self.options = start_values(options, model)
        self.process: BenchProcess = spawn(log_path=self.log_path, **self.options)
        self.path = self.process.path
        self.exit_code: int | None = None

    def stop(self) -> int:
        if self.exit_code is None:
            self.exit_code = self.process.stop()
        return self.exit_code

    def log_text(self) -> str:
        return self.log_path.read_text() if self.log_path.exists() else ""

    def copy_log(self, out_dir: Path) -> Path:
        dst = Path(out_dir) / "virtual_bench.log"
        shutil.copyfile(self.log_path, dst)
        return dst

    def remove(self) -> None:
        shutil.rmtree(self._dir, ignore_errors=True)
