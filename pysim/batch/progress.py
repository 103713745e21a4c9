"""The terminal progress bar: runs done, failed, runs/s and ETA (tqdm computes rate and ETA)."""

from __future__ import annotations

import sys


class Progress:
    """Counts finished runs; ``initial`` runs were already done (a resumed batch)."""

    def __init__(self, total: int, initial: int = 0, failed: int = 0, enabled: bool = True) -> None:
        from tqdm import tqdm

        self.failed = failed
        self._bar = tqdm(total=total, initial=initial, unit="run", file=sys.stderr, dynamic_ncols=True,
                         mininterval=0.5, disable=not enabled, smoothing=0.1,
                         bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} runs{postfix} "
                                    "[{elapsed}<{remaining}, {rate_fmt}]")
        self._bar.set_postfix_str(f"{failed} failed", refresh=False)

    def update(self, failed: bool) -> None:
        if failed:
            self.failed += 1
            self._bar.set_postfix_str(f"{self.failed} failed", refresh=False)
        self._bar.update(1)

    def close(self) -> None:
        self._bar.close()
