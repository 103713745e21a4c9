"""Per-tick timing of a HIL run, and the three files every HIL run writes from it.

Why a log of its own and not trace columns only: timing is about wall clock (arrival, send,
latency), which a trace on the device's tick grid cannot hold, and an engineer judging a bench
run asks first "were the deadlines kept?". timing.csv has one row per master tick, timing.json
the figures (p50/p99/p99.9/max) and counts, timing_histogram.png their distributions.

Definitions (all in microseconds):
- period error: device timestamp of telemetry k minus that of k-1, minus the period (how well the
  device kept its clock; the virtual bench stamps at its wake-up);
- arrival jitter: host arrival (= read) of telemetry k minus that of k-1, minus the period;
- latency: command sent minus telemetry arrival (the host's compute latency, engine + blocks);
- host wait bound: arrival minus the earliest arrival the device's timestamps allow
  (:class:`ArrivalClock`): an upper bound of how long a frame waited for the host (it also holds
  any delay of the device between stamping and sending a frame);
- commands not applied by the next tick: the device's ``last_cmd_seq`` in telemetry k+1 is not
  our command k (it came too late for the device, or was lost): the device's own count of misses;
- command age: what the device reports in telemetry k, the age of the last setpoint it applied.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

FLAG_GAP = 1  # telemetry of this tick lost: outputs held
FLAG_LATE = 2  # this tick's command missed the deadline: not sent, the device held its goal
FLAG_STALE = 4  # a telemetry frame of an earlier tick arrived late and was discarded
FLAG_NOT_APPLIED = 8  # this telemetry's last_cmd_seq is not our previous command: it came too late for the device (or was lost)

COLUMNS = ("tick", "device_tick", "device_time_us", "arrival_s", "earliest_arrival_s", "command_sent_s", "latency_us",
           "device_command_age_us", "status", "flags")


class ArrivalClock:
    """The earliest a telemetry frame can have arrived, from the device's timestamps.

    Why: the host stamps a frame when it reads it; if it was busy (a GC pause, another process on
    a shared core) the frame waited in the OS buffer, or the device sent it late after stamping
    it. A frame cannot arrive sooner after its stamp than the fastest frame of the last ~1 s did
    (two windows, so device/host clock drift of 50 ppm costs < 0.1 us), so ``device stamp + that
    minimum`` bounds the arrival from below. The deadline runs from the read (what the host can
    know); ``read - earliest`` (timing.json: ``host_wait_bound``) is at most the wait the host's
    own delays could add, and the device's ``last_cmd_seq`` says which commands really came late.
    """

    WINDOW = 256

    def __init__(self) -> None:
        self._min_prev = math.inf
        self._min_cur = math.inf
        self._n = 0
        self._last_us = None
        self._wrap_us = 0

    def arrival(self, read_at: float, timestamp_us: int) -> float:
        """``timestamp_us``: the device's 32-bit microsecond stamp of the frame (unwrapped here)."""
        if self._last_us is not None and timestamp_us < self._last_us - 2**31:
            self._wrap_us += 2**32
        self._last_us = timestamp_us
        device_time = (timestamp_us + self._wrap_us) * 1e-6
        offset = read_at - device_time
        self._min_cur = min(self._min_cur, offset)
        self._n += 1
        if self._n == self.WINDOW:
            self._min_prev, self._min_cur, self._n = self._min_cur, math.inf, 0
        return min(read_at, device_time + min(self._min_prev, self._min_cur))


@dataclass
class TimingLog:
    """Preallocated per-tick columns (no allocation in the loop); grows if a run is longer."""

    period: float
    capacity: int = 16
    DELIVERY_WINDOW: ClassVar[int] = 8
    LATE_DELIVERY_US: ClassVar[float] = 400.0  # a fifth of the bench's 2 ms period
    n: int = 0
    counts: dict[str, int] = field(default_factory=lambda: {"misses": 0, "lost_telemetry": 0, "late_commands": 0,
                                                             "stale_telemetry": 0, "max_consecutive_misses": 0,
                                                             "commands_not_applied_by_next_tick": 0})

    def __post_init__(self) -> None:
        self.cols = {c: np.full(self.capacity, np.nan) for c in COLUMNS}

    def new_tick(self, tick: int) -> int:
        if self.n == self.capacity:
            self.capacity *= 2
            for c, a in self.cols.items():
                b = np.full(self.capacity, np.nan)
                b[:a.size] = a
                self.cols[c] = b
        i = self.n
        self.cols["tick"][i] = tick
        self.cols["flags"][i] = 0
        self.n += 1
        return i

    def set(self, i: int, **values: float) -> None:
        for k, v in values.items():
            self.cols[k][i] = v

    def flag(self, i: int, bit: int) -> None:
        self.cols["flags"][i] = int(self.cols["flags"][i]) | bit

    def column(self, name: str) -> np.ndarray:
        return self.cols[name][:self.n]

    # ------------------------------------------------------------------ figures
    def period_error_us(self) -> np.ndarray:
        """Device clock: consecutive device ticks only (a lost frame leaves no pair)."""
        tick, ts = self.column("device_tick"), self.column("device_time_us")
        ok = np.isfinite(tick[1:]) & np.isfinite(tick[:-1]) & (np.diff(tick) == 1)
        d = np.diff(ts)[ok]
        d = np.where(d < -2**31, d + 2**32, d)  # the 32-bit microsecond clock wraps every ~71 min
        return d - self.period * 1e6

    def arrival_jitter_us(self) -> np.ndarray:
        tick, arr = self.column("device_tick"), self.column("arrival_s")
        ok = np.isfinite(tick[1:]) & np.isfinite(tick[:-1]) & (np.diff(tick) == 1)
        return (np.diff(arr)[ok] - self.period) * 1e6

    def host_wait_us(self) -> np.ndarray:
        w = (self.column("arrival_s") - self.column("earliest_arrival_s")) * 1e6
        return w[np.isfinite(w)]

    def delivery_delay_us(self) -> np.ndarray:
        """Per tick, how much later than the fastest of the DELIVERY_WINDOW frames before it (device
        stamp to host read) this telemetry frame reached the host; NaN where not known.

        Why: a setpoint misses the device's next tick when its telemetry reached the host late, or
        when the host, the wire or the device were slow. Measured 2026-12-18 on the 2-core VM, 95% of
        the misses of hil_emulated and hil_virtual came right after a frame read 0.4-3.5 ms late
        while the device had sent it on time (the emulator's log) and the host sat in select(): the
        machine's pseudo-terminal delivery, which a bench's USB link does not share. A window of
        a few frames, not the whole run, so that a device clock drifting against the host's (an
        emulator that slips) is not taken for a delay."""
        arr, stamp = self.column("arrival_s"), self.column("device_time_us")
        off = (arr - stamp * 1e-6) * 1e6
        out = np.full(off.size, np.nan)
        w = self.DELIVERY_WINDOW
        if off.size > w:
            with np.errstate(invalid="ignore"):
                before = np.lib.stride_tricks.sliding_window_view(off[:-1], w)
                out[w:] = off[w:] - np.nanmin(np.where(np.isfinite(before), before, np.inf), axis=1)
        return out

    def not_applied_split(self) -> dict[str, Any]:
        """Setpoints the device had not applied by its next tick, split by whether the telemetry
        they answered reached the host late (``delivery_delay_us`` above LATE_DELIVERY_US)."""
        flags = np.nan_to_num(self.column("flags")).astype(np.int64)
        missed = np.nonzero((flags & FLAG_NOT_APPLIED) != 0)[0]
        missed = missed[missed > 0]
        late = self.delivery_delay_us()[missed - 1] > self.LATE_DELIVERY_US
        return {"after_late_delivery": int(np.sum(late)), "other": int(missed.size - np.sum(late)),
                "late_delivery_us": self.LATE_DELIVERY_US, "window_frames": self.DELIVERY_WINDOW}

    def latency_us(self) -> np.ndarray:
        lat = self.column("latency_us")
        return lat[np.isfinite(lat)]

    def command_age_us(self) -> np.ndarray:
        age = self.column("device_command_age_us")
        return age[np.isfinite(age) & (age < 0xFFFF)]

    @staticmethod
    def figures(x: np.ndarray) -> dict[str, Any]:
        if x.size == 0:
            return {"n": 0}
        p = np.percentile(x, [50, 99, 99.9])
        return {"n": int(x.size), "p50_us": float(p[0]), "p99_us": float(p[1]), "p999_us": float(p[2]),
                "max_us": float(x.max()), "min_us": float(x.min())}

    def summary(self, extra: dict[str, Any]) -> dict[str, Any]:
        return {
            "period_s": self.period,
            "ticks": self.n,
            "device_period_error": self.figures(self.period_error_us()),
            "host_arrival_jitter": self.figures(self.arrival_jitter_us()),
            "host_latency": self.figures(self.latency_us()),
            "host_wait_bound": self.figures(self.host_wait_us()),
            "device_command_age": self.figures(self.command_age_us()),
            "counts": dict(self.counts),
            "not_applied_by_next_tick": self.not_applied_split(),
            **extra,
        }

    # ------------------------------------------------------------------ files
    def write_csv(self, path: Path) -> Path:
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS)
            ints = {"tick", "device_tick", "device_time_us", "device_command_age_us", "status", "flags"}
            for i in range(self.n):
                row = []
                for c in COLUMNS:
                    v = self.cols[c][i]
                    row.append("" if not math.isfinite(v) else (str(int(v)) if c in ints else f"{v:.9g}"))
                w.writerow(row)
        return path

    @staticmethod
    def write_json(path: Path, summary: dict[str, Any]) -> Path:
        path.write_text(json.dumps(summary, indent=2) + "\n")
        return path

    def write_histogram(self, path: Path, title: str) -> Path:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        panels = [("device period error [us]", self.period_error_us()),
                  ("host arrival jitter [us]", self.arrival_jitter_us()),
                  ("host latency (command sent - telemetry arrival) [us]", self.latency_us()),
                  ("device-reported command age [us]", self.command_age_us()),
                  ("host wait bound (arrival - earliest possible) [us]", self.host_wait_us())]
        fig, axes = plt.subplots(3, 2, figsize=(10, 9))
        axes.flat[-1].axis("off")
        for ax, (label, x) in zip(axes.flat, panels, strict=False):  # 6 axes, 5 panels: the last one is off
            if x.size:
                ax.hist(x, bins=80, color="tab:blue")
                ax.set_yscale("log")
                f = self.figures(x)
                ax.set_title(f"p50 {f['p50_us']:.0f}  p99 {f['p99_us']:.0f}  p99.9 {f['p999_us']:.0f}  max {f['max_us']:.0f}",
                             fontsize=9)
            ax.set_xlabel(label)
        fig.suptitle(title + f" ({self.n} ticks, {self.counts['misses']} misses)")
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return path
