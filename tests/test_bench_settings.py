"""The HIL bench component's bad settings, refused at load (or at open) with the problem and the fix.

Why a file apart from tests/test_hil_bridge.py: nothing here keeps a device clock. A port that
is no serial device and a ``virtual = {...}`` value the bench would refuse are caught before any
port opens or any child starts, so these tests run in the quick tier on a busy machine. Each
loads scenarios/hil_virtual.toml with one setting changed, through the real loader and CLI.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import pysim
from hil.bridge.port import not_a_serial_device, why_it_would_not_open
from hil.bridge.stall import host_stall
from hil.bridge.timing import FLAG_NOT_APPLIED, ArrivalClock, TimingLog
from hil.protocol import Status, Telemetry
from pysim.cosim.errors import SystemFileError

ROOT = Path(__file__).resolve().parent.parent
HIL_VIRTUAL = ROOT / "scenarios" / "hil_virtual.toml"
VIRTUAL = 'virtual = { manifold = { q_u = 0.39269908169872414, p_u = 0.0, I = 10.0 }, watchdog_ticks = 25 }'


def bench_system(tmp_path: Path, port: str = "virtual", virtual: str = "watchdog_ticks = 25") -> Path:
    """hil_virtual.toml with the bench's port and the virtual table's options (after the manifold) replaced."""
    text = HIL_VIRTUAL.read_text()
    assert VIRTUAL in text
    table = f'virtual = {{ manifold = {{ q_u = 0.39, p_u = 0.0, I = 10.0 }}, {virtual} }}'
    text = text.replace(f'port = "virtual", {VIRTUAL}', f'port = "{port}", {table}' if port == "virtual" else f'port = "{port}"')
    text = text.replace('interface = "../hil', f'interface = "{ROOT}/hil')
    path = tmp_path / "bench.toml"
    path.write_text(text)
    return path


def load_error(path: Path) -> str:
    with pytest.raises(SystemFileError) as err:
        pysim.load(path)
    return str(err.value)


def check(path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "pysim", "check", str(path)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("kind", ["regular file", "/dev/null", "folder"])
def test_a_port_that_is_no_serial_device_is_refused_at_load(fmu_dir, tmp_path, kind):
    port = {"regular file": tmp_path / "ttyACM0", "/dev/null": Path("/dev/null"), "folder": tmp_path}[kind]
    if kind == "regular file":
        port.write_text("")
    res = check(bench_system(tmp_path, str(port)))
    assert res.returncode == 2, res.stdout + res.stderr
    want = {"regular file": "(a regular file)", "/dev/null": "(a character device of class 'mem', not a terminal)",
            "folder": "(a folder)"}[kind]
    assert f'port = "{port}" is not a serial device {want}' in res.stderr
    assert "python -m serial.tools.list_ports" in res.stderr and '"virtual"' in res.stderr
    assert "Traceback" not in res.stderr and "Inappropriate ioctl" not in res.stderr


def test_a_port_that_may_be_one_passes_the_load(fmu_dir, tmp_path):
    """A missing path (the bench not plugged in yet) and a pty pass: only the open can tell."""
    assert not_a_serial_device(str(tmp_path / "ttyUSB9")) is None
    primary, secondary = os.openpty()
    try:
        assert not_a_serial_device(os.ttyname(secondary)) is None
        assert why_it_would_not_open(os.ttyname(secondary)) is None
    finally:
        os.close(primary)
        os.close(secondary)
    assert pysim.load(bench_system(tmp_path, str(tmp_path / "ttyUSB9"))).components["bench"] is not None


def test_a_port_that_became_a_file_after_the_load_fails_the_run_by_name(fmu_dir, tmp_path):
    port = tmp_path / "ttyACM0"
    system = pysim.load(bench_system(tmp_path, str(port)), stop_time=0.1)
    port.write_text("")
    result = pysim.simulate(system)
    assert result.status == "failed" and f'port = "{port}" is not a serial device (a regular file)' in result.error
    assert why_it_would_not_open(str(port)) == not_a_serial_device(str(port))


@pytest.mark.parametrize(("setting", "said"), [
    ("encoder_noise = -1", "virtual.encoder_noise must be >= 0, got -1 (bar angle noise std [counts], default 0)"),
    ('encoder_noise = "lots"', "virtual.encoder_noise must be a finite number, got 'lots'"),
    ("encoder_noise = nan", "virtual.encoder_noise must be a finite number, got nan"),
    ("drop = 1.5", "virtual.drop must be <= 1, got 1.5"),
    ("period = 0", "virtual.period must be > 0, got 0"),
    ("period = 0.0007", "virtual.period 0.0007 must be a whole multiple of virtual.inner_step 0.0005"),
    ("watchdog_ticks = 25.0", "virtual.watchdog_ticks must be an integer, got 25.0"),
    ("no_hold = 1", "virtual.no_hold must be true or false, got 1"),
    ("stall_after = -0.5", "virtual.stall_after must be >= 0, got -0.5"),
    ("encodr_noise = 1", "virtual: unknown option(s) ['encodr_noise']; the virtual bench takes: bad_servo_after, baud"),
])
def test_virtual_bench_settings_are_checked_at_load(fmu_dir, tmp_path, setting, said):
    """Each was accepted at load before (or dumped the bench's argparse usage when the run started)."""
    assert said in load_error(bench_system(tmp_path, virtual=setting))


def test_every_bad_virtual_setting_is_listed_at_once_by_check(fmu_dir, tmp_path):
    res = check(bench_system(tmp_path, virtual='encoder_noise = "lots", seed = 1.5, q_u = nan'))
    assert res.returncode == 2
    for said in ("virtual.encoder_noise must be a finite number", "virtual.seed must be an integer, got 1.5",
                 "virtual.q_u must be a finite number, got nan"):
        assert said in res.stderr
    assert "usage:" not in res.stderr and "Traceback" not in res.stderr


def test_the_virtual_bench_cli_applies_the_same_rules():
    res = subprocess.run([sys.executable, "-m", "hil.virtual_bench", "--encoder-noise", "-1", "--q-u", "nan"],
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=60)
    assert res.returncode == 1
    assert "--encoder-noise must be >= 0, got -1.0" in res.stderr and "--q-u must be a finite number, got nan" in res.stderr


def test_a_virtual_bench_that_does_not_start_leaves_its_log_in_the_run_folder(fmu_dir, tmp_path):
    """The bench cannot find Acrobot.fmu (only the washout filter is in PYSIM_FMU_DIR): the error
    quotes its last log line and names virtual_bench.log in the run folder, which is there (the
    message pointed at a temporary folder that was gone after the run)."""
    partial = tmp_path / "fmus"
    partial.mkdir()
    (partial / "WashoutFilter.fmu").write_bytes((Path(fmu_dir) / "WashoutFilter.fmu").read_bytes())
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYSIM_FMU_DIR": str(partial)}
    res = subprocess.run([sys.executable, "-m", "pysim", "run", str(HIL_VIRTUAL), "--out", str(out), "--stop-time", "0.1",
                          "--no-plots"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 1, res.stderr
    assert f"the virtual bench did not start (exit 2): virtual_bench: no FMU {partial / 'Acrobot.fmu'}" in res.stderr
    assert "its whole log is virtual_bench.log in the run folder" in res.stderr and "/tmp/hil_bridge_" not in res.stderr
    assert "no FMU" in (out / "virtual_bench.log").read_text()
    run = json.loads((out / "run.json").read_text())
    assert run["status"] == "failed" and "virtual_bench.log" in run["files"]


def stalled_log(stall_s: float, watchdog_ticks: int = 25, period: float = 0.002) -> tuple[TimingLog, list[Telemetry]]:
    """The figures the bridge keeps for a host stopped ``stall_s`` after tick 19 of a 2 ms device (as
    tests/bad_input_battery.py's stop of a real run gives): ticks 0..19 read 0.2 ms after their
    stamp, then every frame stamped during the stall read at once when the host resumes; the run
    ends on the 20th late command (tick 39), and the frames after it (``later``) show the device's
    watchdog trip ``watchdog_ticks`` periods after the last command, or not."""
    log, clock = TimingLog(period, capacity=64), ArrivalClock()
    resume = 20 * period + stall_s
    later = []
    for k in range(20 + int(stall_s / period)):
        stamp = 1_000_000 + int(k * period * 1e6)  # the device's clock: ARM at 1 s
        read = k * period + 2e-4 if k < 20 else resume
        age = min(0xFFFF, int((k - 19) * period * 1e6)) if k >= 20 else 200
        tripped = age >= watchdog_ticks * period * 1e6
        status = int(Status.WATCHDOG | Status.SAFE) if tripped else int(Status.ARMED)
        if k < 40:
            row = log.new_tick(k)
            log.set(row, device_tick=100 + k, device_time_us=stamp, arrival_s=read,
                    earliest_arrival_s=clock.arrival(read, stamp), status=status)
        else:
            later.append(Telemetry(tick=100 + k, timestamp_us=stamp, last_cmd_age_us=age, status=status))
    return log, later


def test_a_host_stall_is_named_with_the_devices_watchdog():
    """The bridge's figures tell a host stall from a bad link: frames that waited 100 ms to be read.
    The note says so, when (on the device's clock) and what the device's watchdog did."""
    log, later = stalled_log(0.1)
    note = host_stall(log, recent=22, period=0.002, armed_us=1_000_000, watchdog_ticks=25, later=later)
    assert note is not None and note.startswith("this host process stalled: the telemetry of device tick 120 (0.040 s "
                                                "after ARM on the device's clock) waited 100 ms to be read, with the frames")
    assert ("meanwhile the device's watchdog tripped at its tick 144 (0.088 s after ARM, the last command it applied "
            "50.0 ms old; its limit is 25 periods, 50 ms) and it went to SAFE") in note
    log, later = stalled_log(0.1, watchdog_ticks=100)
    note = host_stall(log, recent=22, period=0.002, armed_us=1_000_000, watchdog_ticks=100, later=later)
    assert ("the device's watchdog had not tripped by its tick 169 (the last command it applied over 65 ms old; its "
            "limit is 100 periods, 200 ms)") in note  # the device's age saturates at 65535 us
    on_time, _ = stalled_log(0.0)
    assert host_stall(on_time, recent=22, period=0.002, armed_us=1_000_000, watchdog_ticks=25, later=[]) is None


def test_setpoints_not_applied_are_split_by_the_telemetrys_delivery():
    """A setpoint that missed the next tick after its telemetry reached the host 1.2 ms late is the
    machine's delivery; one after an on-time frame is the host's or the device's own. A device
    clock drifting against the host's (an emulator falling behind) is no delivery delay."""
    log = TimingLog(0.002, capacity=64)
    for k in range(40):
        row = log.new_tick(k)
        stamp = 2000 * k
        read = stamp * 1e-6 + 100e-6 + 20e-6 * k + (1.2e-3 if k == 20 else 0.0)  # 20 us/tick of drift
        log.set(row, device_tick=k, device_time_us=stamp, arrival_s=read)
        if k in (21, 30):
            log.flag(row, FLAG_NOT_APPLIED)
    delay = log.delivery_delay_us()
    assert delay[20] > 1100 and np.nanmax(np.delete(delay, 20)) < TimingLog.LATE_DELIVERY_US
    split = log.not_applied_split()
    assert (split["after_late_delivery"], split["other"]) == (1, 1)
    assert log.summary({})["not_applied_by_next_tick"] == split
