"""The folder layout is the architecture: the engine knows no plant family.

Why a test: "pysim/cosim never imports a plant family" is easy to break with one convenient
import, and then a second plant family means editing the engine.  This reads the engine's
source (every import statement, every string) rather than trusting a grep done once.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENGINE = ROOT / "pysim" / "cosim"
FAMILIES = [p.name for p in (ROOT / "pysim").iterdir() if p.is_dir() and p.name not in ("cosim", "__pycache__")]


def test_engine_imports_no_plant_family_or_signal_helpers():
    assert {"acrobot", "signals"} <= set(FAMILIES)
    for path in ENGINE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for name in names:
                parts = name.split(".")
                assert not (parts[0] == "pysim" and len(parts) > 1 and parts[1] in FAMILIES), f"{path}: imports {name}"


def test_engine_names_no_acrobot_signal():
    words = ("acrobot", "q_u", "q_a", "p_u", "dq_u", "vnhc")
    for path in ENGINE.rglob("*.py"):
        text = path.read_text().lower()
        for w in words:
            assert w not in text, f"{path} mentions {w!r}"
