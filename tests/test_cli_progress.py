"""The CLI's progress bar: none for a run that ends within its delay, a tqdm bar after it."""

from __future__ import annotations

import sys

from pysim import cli


def test_no_bar_within_the_delay(capsys, monkeypatch) -> None:
    monkeypatch.delitem(sys.modules, "tqdm", raising=False)
    bar = cli._Bar(1000)
    bar.update_to(500, 1000)
    bar.close()
    assert bar._bar is None
    assert "tqdm" not in sys.modules  # a short run never imports it
    assert capsys.readouterr().err == ""


def test_bar_after_the_delay_counts_absolute_ticks(capsys, monkeypatch) -> None:
    monkeypatch.setattr(cli._Bar, "DELAY", 0.0)
    bar = cli._Bar(1000)
    bar.update_to(250, 1000)
    bar.update_to(1000, 1000)
    assert bar._bar is not None and bar._bar.n == 1000
    bar.close()
    assert "1.00k/1.00k" in capsys.readouterr().err


def test_an_eager_bar_imports_tqdm_before_the_run(monkeypatch) -> None:
    """For a device-clocked run: no import inside the loop."""
    monkeypatch.delitem(sys.modules, "tqdm", raising=False)
    bar = cli._Bar(1000, eager=True)
    assert "tqdm" in sys.modules
    bar.update_to(10, 1000)  # within the delay: still no bar shown
    assert bar._bar is None
    bar.close()
