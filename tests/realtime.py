"""Real-time tests on a machine that sometimes stops: a retry that needs the stand-in device's word for it.

Why: the HIL tests run a 2 ms device clock against a host on a shared 2-core VM, and the VM stops
now and then: a process at SCHED_FIFO 50 sleeping 1 ms wakes up to ~5 ms late on an idle machine and
up to ~30 ms late on a loaded one, with the CPU idle or running a lower priority meanwhile (a kernel
trace of sched_switch/sched_wakeup shows it): the wake-up itself comes late, which no priority
fixes. A stop longer than a test's limits allow (a 10 ms firmware watchdog, a 40 ms link timeout)
ends the run as the product must end it, and says nothing of the code under test.

So a test marked ``@realtime(stall_ms=...)`` is repeated, up to ``attempts`` times in all, only when
an attempt failed *and* the stand-in device's own clock says the machine stopped for ``stall_ms``
or more during it: the virtual bench's pacer woke that late (``period_error.max_us`` of its STATS
line), or the emulator fell that far behind real time (``lag_max_ms``). Both run at SCHED_FIFO 10,
above the host, and keep these figures anyway: the evidence costs the run nothing. (A monitor
process of its own did: at SCHED_FIFO 50, waking every 1 ms or every 10 ms, it multiplied a 10 s
virtual run's missed deadlines, 6 rounds in rotating order: median 18 without, 65 and 119 with.)
The STATS lines are read from every ``*.log`` and ``timing.json`` the attempt wrote under its
``tmp_path``. A failure without such evidence fails at once, naming what the device reported;
each repeat is a ``MachineStall`` warning in pytest's summary; a failure in the last attempt
fails with the earlier attempts' reasons attached.

To try a test against a shared VM's stops (6-12 ms, several a second) on a quieter machine, run it under
``python -m tests.machine_stops`` (its docstring says how faithful that is).
"""

from __future__ import annotations

import functools
import json
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest

from hil.stand_in import clock_lateness, log_records


class MachineStall(UserWarning):
    """A real-time test's attempt failed while the machine was stopped; the test was repeated."""


def evidence_files(root: Path) -> dict[Path, float]:
    return {p: p.stat().st_mtime_ns for p in [*root.rglob("*.log"), *root.rglob("timing.json")] if p.is_file()}


def lateness_since(root: Path, before: dict[Path, float]) -> tuple[float, str] | None:
    """The largest device lateness [ms] in the files under ``root`` written since ``before`` was
    taken (``evidence_files``), and where."""
    found: list[tuple[float, str]] = []
    for path, mtime in evidence_files(root).items():
        if before.get(path) == mtime:
            continue
        try:
            text = path.read_text()
        except OSError:
            continue
        if path.name == "timing.json":
            data = json.loads(text)
            records = [data[k] for k in ("virtual_bench", "emulator") if isinstance(data.get(k), dict)]
        else:
            records = log_records(text)
        for r in records:
            late = clock_lateness(r)
            if late is not None:
                found.append((late[0], str(path.relative_to(root))))
    return max(found) if found else None


def realtime(stall_ms: float = 5.0, attempts: int = 3) -> Callable:
    """Repeat the test when an attempt failed while the stand-in device ran ``stall_ms`` or more late
    (see the module's docstring). ``stall_ms``: the shortest stop of the machine that can break the
    test's own limits. Each repeat gets a fresh ``tmp_path`` (a subfolder), so nothing of an earlier
    attempt is read again. The device logs are looked for under the test's ``tmp_path``, or under a
    ``bench_factory``'s, whose benches are stopped first (a bench writes its STATS as it stops).

    The test also gets pytest's ``realtime`` marker, so that the quick tier (``-m "not realtime"``)
    leaves it out without a second mark to forget."""

    def wrap(test: Callable) -> Callable:
        @functools.wraps(test)
        def run(*args, **kwargs):
            factory = kwargs.get("bench_factory")
            root = factory.tmp_path if factory is not None else kwargs["tmp_path"]
            reasons: list[str] = []
            for attempt in range(1, attempts + 1):
                if attempt > 1 and "tmp_path" in kwargs:
                    kwargs["tmp_path"] = root / f"attempt{attempt}"
                    kwargs["tmp_path"].mkdir()
                before = evidence_files(root)
                try:
                    return test(*args, **kwargs)
                except (Exception, pytest.fail.Exception) as e:
                    if factory is not None:
                        factory.stop_all()
                    late = lateness_since(root, before)
                    what = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"[:300]
                    for r in reasons:
                        e.add_note(f"earlier attempt repeated after a machine stall: {r}")
                    if late is None or late[0] < stall_ms:
                        seen = ("no device STATS found" if late is None
                                else f"the device ran at most {late[0]:.1f} ms late ({late[1]})")
                        e.add_note(f"attempt {attempt} of {attempts}: {seen}, under the {stall_ms:g} ms that would "
                                   "show a machine stall, so the failure is the test's own")
                        raise
                    reason = f"attempt {attempt}: {what} (the device ran {late[0]:.1f} ms late: {late[1]})"
                    if attempt == attempts:
                        e.add_note(f"all {attempts} attempts failed during machine stalls of {stall_ms:g} ms or more; "
                                   f"the last: {reason}")
                        raise
                    reasons.append(reason)
                    warnings.warn(MachineStall(f"{test.__name__} repeated: {reason}"), stacklevel=1)

        return pytest.mark.realtime(run)

    return wrap
