"""The three layers side by side: bench_servo (co-simulation), hil_virtual (the virtual bench over
a pty) and hil_emulated (the bench's firmware on an emulated ATmega2560), each a whole 30 s run
from the same start, as ``pysim run`` makes it.

    python benchmarks/bench_layers.py [--emulated-runs 3] [--stop-time 30]

Why a script: hil/README.md's table "Three layers side by side" and its round-trip shares are
these figures; a change to the firmware, the emulator, the bridge or the master's coupling moves
them, and they should be re-measured the same way each time.  Printed per run: status, rotation
onset, p_u at onset, rotations, the hip's tracking error q_a(k+1) - q_a_ref(k) (RMS and max before
the onset, RMS over the run), and for the HIL runs their timing.json: the device's period error,
the host's latency (telemetry read -> setpoint written), late commands, lost telemetry, setpoints
the device had not applied by its next tick (and how many of them answered a telemetry frame that
reached the host late: timing.json's ``not_applied_by_next_tick``), and the emulator's lag and slips.

Then the round trip from tick k's sample to setpoint k's arrival on the device's clock (the
period minus the age of the last command at tick k+1, p50), split into its layers: the wire
(telemetry and setpoint bytes at the link's baud, 10 bits a byte), the host (its own read ->
write latency, p50) and the rest (the device's time from the sample to the first telemetry byte
and from the setpoint's last byte to its decode, plus the pty and, for the emulator, its 100 us
pacing).  The machine is what it is: run it with nothing else running and say the load
(printed).  Nothing fails on a figure.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # the repo's packages, run as a script

from hil.bridge.timing import FLAG_NOT_APPLIED  # noqa: E402

TELEMETRY_WIRE, SETPOINT_WIRE = 38, 21  # bytes on the wire with both delimiters (docs/hil-protocol.md)


def run(scenario: str, out: Path, stop_time: float) -> dict[str, Any]:
    """One ``pysim run``, and what its folder says."""
    cmd = [sys.executable, "-m", "pysim", "run", str(REPO / "scenarios" / scenario), "--out", str(out),
           "--no-plots", "--stop-time", str(stop_time)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=stop_time * 4 + 120)
    info: dict[str, Any] = {"exit": proc.returncode, "message": (proc.stdout + proc.stderr).strip().splitlines()[-1:]}
    run_json = out / "run.json"
    info["status"] = json.loads(run_json.read_text()).get("status") if run_json.is_file() else "no run.json"
    summary = out / "summary.json"
    info["summary"] = json.loads(summary.read_text()) if summary.is_file() else {}
    timing = out / "timing.json"
    info["timing"] = json.loads(timing.read_text()) if timing.is_file() else None
    import pyarrow.csv as pacsv

    log = out / "emulator.log"
    if log.is_file() and (out / "timing.csv").is_file():
        info["away_from_slips"] = away_from_slips(log.read_text(), pacsv.read_csv(out / "timing.csv"))
    trace = out / "trace.csv"
    if trace.is_file():
        table = pacsv.read_csv(trace)
        cols = table.column_names
        t = table.column("time").to_numpy()
        q_a = table.column(next(c for c in cols if c.endswith(".q_a") and c.split(".")[0] in ("plant", "bench"))).to_numpy()
        ref = table.column("controller.q_a_ref").to_numpy()
        err = q_a[1:] - ref[:-1]
        onset = info["summary"].get("rotation_onset_s")
        before = err[t[1:] <= onset] if onset is not None else err
        info["tracking"] = (float(np.sqrt(np.mean(before ** 2))), float(np.max(np.abs(before))),
                            float(np.sqrt(np.mean(err ** 2))))
    return info


SLIP_WINDOW = (-0.005, 0.030)  # s around a slip: its lag builds up before it, the catch-up runs after


def away_from_slips(log: str, timing: Any) -> tuple[int, int]:
    """(setpoints not applied by the next tick, ticks) over the ticks farther than SLIP_WINDOW from
    every slip the emulator logged: the firmware's own figure, without the moments the machine
    stopped the emulator (its catch-up runs emulated time ahead of the host's clock, so answers
    on time by the wall clock arrive late in emulated time).  The device's clock (Timer1, from
    boot) stands for the emulated time of the log (from power-on; they differ by the boot)."""
    import re

    slips = np.array([float(t) for t in re.findall(r"^t=([0-9.]+) SLIP ", log, re.M)])
    t = timing.column("device_time_us").to_numpy() * 1e-6
    missed = (timing.column("flags").to_numpy().astype(np.int64) & FLAG_NOT_APPLIED) != 0
    near = np.zeros(len(t), dtype=bool)
    for s in slips:
        near |= (t >= s + SLIP_WINDOW[0]) & (t <= s + SLIP_WINDOW[1])
    return int(np.sum(missed & ~near)), int(np.sum(~near))


def fmt(x: Any, spec: str = ".3f") -> str:
    return "—" if x is None else format(x, spec)


def main(emulated_runs: Annotated[int, typer.Option(help="hil_emulated runs")] = 3,
         stop_time: Annotated[float, typer.Option(help="seconds per run")] = 30.0) -> None:
    """Print the three layers' figures side by side (module docstring)."""
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    runs: list[tuple[str, dict[str, Any]]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, scenario in [("bench_servo", "bench_servo.toml"), ("hil_virtual", "hil_virtual.toml"),
                               *[(f"hil_emulated #{i + 1}", "hil_emulated.toml") for i in range(emulated_runs)]]:
            runs.append((name, run(scenario, Path(tmp) / name.replace(" #", "_"), stop_time)))
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    rows: list[tuple[str, list[str]]] = []

    def row(label: str, f: Any) -> None:
        cells = []
        for _, info in runs:
            try:
                cells.append(f(info))
            except (KeyError, TypeError, StopIteration):
                cells.append("—")
        rows.append((label, cells))

    def timing(info: dict, *keys: str) -> Any:
        v = info["timing"]
        for k in keys:
            v = v[k]
        return v

    row("run", lambda i: i["status"])
    row("rotation onset [s]", lambda i: fmt(i["summary"].get("rotation_onset_s")))
    row("p_u at onset", lambda i: fmt(i["summary"].get("pu_at_onset")))
    row("rotations", lambda i: str(i["summary"].get("n_rotations")))
    row("tracking before onset RMS / max [rad]", lambda i: f"{i['tracking'][0]:.3f} / {i['tracking'][1]:.3f}")
    row("tracking over the run, RMS [rad]", lambda i: f"{i['tracking'][2]:.3f}")
    row("device period error p50/p99.9/max [us]", lambda i: " / ".join(
        f"{timing(i, 'device_period_error', k):.1f}" for k in ("p50_us", "p999_us", "max_us")))
    row("host latency p50/p99/max [ms]", lambda i: " / ".join(
        f"{timing(i, 'host_latency', k) / 1e3:.2f}" for k in ("p50_us", "p99_us", "max_us")))
    row("late commands, lost telemetry", lambda i: f"{timing(i, 'counts', 'late_commands')}, "
        f"{timing(i, 'counts', 'lost_telemetry')} of {timing(i, 'ticks')}")
    row("not applied by the next tick", lambda i: f"{timing(i, 'counts', 'commands_not_applied_by_next_tick')} "
        f"({100 * timing(i, 'counts', 'commands_not_applied_by_next_tick') / timing(i, 'ticks'):.1f}%)")
    row("  of which after a late delivery / other", lambda i: f"{timing(i, 'not_applied_by_next_tick', 'after_late_delivery')}"
        f" / {timing(i, 'not_applied_by_next_tick', 'other')}")
    row("emulator lag max [ms], slips", lambda i: f"{timing(i, 'emulator', 'lag_max_ms'):.1f}, "
        f"{timing(i, 'emulator', 'slips')}")
    row("not applied, away from the slips", lambda i: f"{i['away_from_slips'][0]} of {i['away_from_slips'][1]} "
        f"({100 * i['away_from_slips'][0] / i['away_from_slips'][1]:.1f}%)")
    width = max(len(label) for label, _ in rows)
    names = [name for name, _ in runs]
    cw = max(16, *map(len, names))
    print(f"{'':{width}s}  " + "  ".join(f"{n:>{cw}s}" for n in names))
    for label, cells in rows:
        print(f"{label:{width}s}  " + "  ".join(f"{c:>{cw}s}" for c in cells))

    print("\nround trip, tick k's sample -> setpoint k on the device (p50, device clock), and its layers [ms]:")
    for name, info in runs:
        t = info["timing"]
        if not t:
            continue
        tick_ms = t["period_s"] * 1e3
        age = t["device_command_age"]["p50_us"] / 1e3
        baud = t["link"].get("baud")
        wire = (TELEMETRY_WIRE + SETPOINT_WIRE) * 10 / baud * 1e3 if baud and t["link"].get("port") == "emulated" else 0.0
        host = t["host_latency"]["p50_us"] / 1e3
        trip = tick_ms - age
        print(f"  {name:18s} round trip {trip:.3f} = wire {wire:.3f} + host {host:.3f} + device and pty {trip - wire - host:.3f}"
              f"{'' if wire else ' (the virtual bench: no wire time unless virtual.baud is set)'}")
    failed = [n for n, i in runs if i["status"] != "completed"]
    if failed:
        print(f"\nnot completed: {', '.join(failed)}: " + "; ".join(" ".join(dict(runs)[n]["message"]) for n in failed))
    emu = [i["timing"]["device_period_error"]["p999_us"] for n, i in runs if n.startswith("hil_emulated") and i["timing"]]
    if emu:
        print(f"\nhil_emulated device period error p99.9 over {len(emu)} runs: median {statistics.median(emu):.1f} us, "
              f"max {max(emu):.1f} us")


if __name__ == "__main__":
    typer.run(main)
