"""What the HIL tests share: `pysim check` run as a child, with every process it starts recorded.

Why watch /proc rather than trust the code: "check opens no port and starts no device" is the
rule a user relies on before plugging in a bench; a child started and ended within the check is
only visible while it runs.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def check_and_its_children(scenario: Path) -> tuple[int, str, list[str]]:
    """(exit code, output, command lines of every child) of `python -m pysim check scenario`."""
    proc = subprocess.Popen([sys.executable, "-m", "pysim", "check", str(scenario)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    commands: dict[str, str] = {}
    while proc.poll() is None:  # watch the check's children while it runs (the FMU binary probe has some)
        for f in Path(f"/proc/{proc.pid}/task").glob("*/children"):
            try:
                for pid in f.read_text().split():
                    commands.setdefault(pid, Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode())
            except OSError:
                pass
        time.sleep(0.002)
    return proc.returncode, proc.stdout.read(), list(commands.values())
