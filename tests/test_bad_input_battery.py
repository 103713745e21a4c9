"""Issue 22's bad inputs, all of them, as real commands: none unclear, none lost.

Why one test over the whole battery: the battery's point is the count (a reviewer who finds a
new bad input adds a case and the same rules apply), and each case is itself a real command in
a fresh folder, so the test is the battery run as a user would run it.  The rules for clear,
unclear and lost are in tests/bad_input_battery.py's docstring.
"""

from __future__ import annotations

import pytest

from tests.bad_input_battery import cases, main

pytestmark = pytest.mark.slow  # 48 real commands, API calls and short virtual-bench runs: ~1.5 min on the shared 2-core VM


def test_every_bad_input_is_clear_and_nothing_is_lost(fmu_dir, capsys):
    counts = main()
    report = capsys.readouterr().out
    assert counts["unclear"] == 0 and counts["lost"] == 0, report
    assert counts["clear"] + counts["skipped"] == len(cases()) and counts["clear"] >= len(cases()) - 8, report
