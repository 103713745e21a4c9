"""The HIL bridge against the virtual bench over a real pty (no mocks): a run, each fault's
documented outcome, the safe shutdown on Ctrl-C/SIGTERM, and load-time checks that open no port.

Why the tests loosen two timing limits (``LOOSE``): this machine is shared by several agents (load
3-5 on 2 cores, measured); there the host misses ~1% of its 1 ms deadlines (a few ms of scheduling
delay now and then, see benchmarks/bench_hil.py), and a run with the defaults (5 consecutive misses,
6 ms of silence) can end on the machine's load rather than on what a test checks. The tests are
about function; the timing targets are the benchmark's. The tests of the limits themselves (stall,
disconnect) are loosened too: a shared VM stops for 6-8 ms several times a second, so a test on the
default 6 ms silence would measure the machine. LOOSE_TIMING's 40 ms of silence rides out a stop of
up to ~38 ms (the machine's stops reach ~30 ms, and a 20 ms limit does not outlast
tests/machine_stops.py's 15-30 ms stops over a 10 s run), and LOOSE_DEVICE's 25-period watchdog
(50 ms) stays above it; the stall test needs its silence limit under that watchdog, so it keeps
20 ms (STALL_TIMING).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import pysim
from hil.bridge import BenchComponent
from hil.bridge.interface import model_description_xml
from hil.protocol import PROTOCOL_VERSION
from pysim.cosim.errors import SystemFileError
from tests.hil_support import check_and_its_children, freeze_child, rows_in
from tests.realtime import realtime

pytestmark = pytest.mark.realtime

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "hil_virtual.toml"
START = {"manifold": {"q_u": 0.39269908169872414, "p_u": 0.0, "I": 10.0}}
LOOSE_TIMING = {"max_consecutive_misses": 20, "link_timeout": 0.04}  # stops up to ~38 ms, under the device's 50 ms watchdog
# the stall test's: the host's silence limit under that watchdog, with room
STALL_TIMING = {"max_consecutive_misses": 20, "link_timeout": 0.02}
PERIOD = 0.002  # the device's tick [s]
US = 2e-6  # the device's stamps and ages are whole microseconds, cut down: a difference of them may gain up to 2 us
LOOSE_DEVICE = {"watchdog_ticks": 25}  # the virtual device's watchdog must not trip before the host's limit


def hil(tmp_path: Path, stop: float, name: str, virtual: dict | None = None, timing: dict | None = None,
        **overrides) -> tuple[pysim.Result, Path]:
    system = pysim.load(SCENARIO, stop_time=stop, overrides={
        "bench.virtual": {**START, **(virtual or {})}, **({"bench.timing": timing} if timing else {}), **overrides})
    out = tmp_path / name
    return pysim.simulate(system, out), out


def timing(out: Path) -> dict:
    return json.loads((out / "timing.json").read_text())


def device_rows(out: Path) -> list[list[str]]:
    """timing.csv's rows that carry a telemetry (a missed tick has no device columns)."""
    return [r.split(",") for r in (out / "timing.csv").read_text().splitlines()[1:] if r.split(",")[2]]


def device_seconds(out: Path) -> float:
    """From the first to the last telemetry of the run, on the device's own clock (timing.csv)."""
    rows = device_rows(out)
    return (int(rows[-1][2]) - int(rows[0][2])) * 1e-6


def device_seconds_since_arm(out: Path) -> float:
    """From ARM to the last telemetry of the run, on the device's own clock: the clock the virtual
    bench times its faults on. ARM's time is the first telemetry's stamp less its command age: the
    device counts arming as a command, and the host sends no setpoint before its first tick.

    Why not from the first telemetry: the run starts a few ticks after ARM, as many as the host takes,
    and each shortens the span from the first telemetry to a fault the bench times from ARM."""
    rows = device_rows(out)
    first_age_us = int(rows[0][7])
    assert first_age_us < 0xFFFF, "the first telemetry's command age saturated: ARM's time is unknown"
    return (int(rows[-1][2]) - int(rows[0][2]) + first_age_us) * 1e-6


def run_json(out: Path) -> dict:
    return json.loads((out / "run.json").read_text())


# ---------------------------------------------------------------------------- no I/O at load
def test_check_opens_no_port(fmu_dir, tmp_path):
    """Loading (what `pysim check` does) constructs the component but opens nothing: a port that
    does not exist passes the check and fails only when the run opens it, with the fix named."""
    system = pysim.load(SCENARIO, overrides={"bench.port": str(tmp_path / "no_such_tty"), "bench.virtual": {}})
    assert system.components["bench"].parameters["port"].endswith("no_such_tty")
    result = pysim.simulate(system, tmp_path / "run")
    assert result.status == "failed" and result.ticks == 0
    assert "cannot open" in result.error and "no_such_tty" in result.error
    assert run_json(tmp_path / "run")["failed_component"]["function"] == "instantiate"


def test_check_virtual_starts_no_bench(fmu_dir):
    """`pysim check` on hil_virtual.toml: ok, and no virtual bench child was started."""
    code, out, commands = check_and_its_children(SCENARIO)
    assert code == 0, out
    assert "class bench: hil.bridge:BenchComponent" in out and out.rstrip().endswith("ok")
    benches = [c for c in commands if "virtual_bench" in c]
    assert benches == [], f"pysim check started a virtual bench: {benches}"


def test_hil_bench_scenario_checks_without_hardware(fmu_dir):
    """The real-hardware scenario validates here, where no /dev/ttyACM0 exists: load opens nothing."""
    system = pysim.load(ROOT / "scenarios" / "hil_bench.toml")
    bench = system.components["bench"]
    assert bench.parameters["port"] == "/dev/ttyACM0" and bench.parameters["zero_encoder"] is True
    assert system.components["controller"].model_from == "bench"


def test_interface_file_is_current_and_checked(fmu_dir, tmp_path):
    """hil/bridge/modelDescription.xml is what `python -m hil.bridge interface` writes, and an
    interface the component does not match is refused naming the variable."""
    assert (ROOT / "hil" / "bridge" / "modelDescription.xml").read_text() == model_description_xml()
    wrong = model_description_xml().replace('name="q_a_ref"', 'name="q_a_setpoint"')
    (tmp_path / "wrong.xml").write_text(wrong)
    data = tomllib.loads(SCENARIO.read_text())
    data["components"]["bench"]["interface"] = str(tmp_path / "wrong.xml")
    with pytest.raises(SystemFileError) as err:
        pysim.load(data, base_dir=SCENARIO.parent)
    assert "q_a_setpoint" in str(err.value) and "lacks" in str(err.value)


def test_bad_settings_listed_at_load():
    with pytest.raises(ValueError) as err:
        BenchComponent("bench", port="virtual", baud=0, calibration={"encoder_cpr": -1, "servo_center": 2000},
                       timing={"deadline": 0}, virtual={"dorp": 0.01})
    text = str(err.value)
    for part in ("baud", "encoder_cpr", "servo_center", "timing.deadline", "dorp", "drop"):
        assert part in text, part


# ---------------------------------------------------------------------------- a run
@realtime(stall_ms=10)
def test_virtual_run_resembles_cosimulated_chain(fmu_dir, tmp_path):
    """10 s against the virtual bench vs bench_servo's co-simulation from the same start.

    Tolerance: both start on the constraint manifold at (pi/8, 0). The HIL run differs by the
    encoder's and servo's quantization (1.5 mrad, 5.1 mrad), the servo's 0.5 ms inner loop
    (bench_servo couples it at 2 ms), the plant being released one period before tick 0, and any
    missed tick. These act like a small perturbation of an energy-pumping orbit, so the traces
    agree closely at first and drift apart in phase later: measured max |q_u difference| 0.013 rad
    over the first second. The test holds the first second to 0.05 rad, the growth of the swing
    (the energy pumping the VNHC does) to 20% at every later peak, and the run's bookkeeping.
    """
    cosim = pysim.simulate(pysim.load(ROOT / "scenarios" / "bench_servo.toml", stop_time=10.0))
    result, out = hil(tmp_path, 10.0, "hil", LOOSE_DEVICE, LOOSE_TIMING)
    assert result.status == "completed", result.error
    assert result.ticks == 5000
    a, b = cosim.signal("plant.q_u"), result.signal("bench.q_u")
    assert np.abs(a[:500] - b[:500]).max() < 0.05
    # swing amplitude per 1 s window
    env_a = np.array([np.abs(a[i:i + 500]).max() for i in range(0, 5000, 500)])
    env_b = np.array([np.abs(b[i:i + 500]).max() for i in range(0, 5000, 500)])
    assert np.all(np.abs(env_b - env_a) <= 0.2 * env_a), (env_a, env_b)
    assert env_b[-1] > 1.5 * env_b[0]  # the controller pumps energy on the bench too
    # quantized outputs: q_u is a whole number of encoder counts, q_a of servo counts
    counts = result.signal("bench.encoder")
    assert np.allclose(b, 2 * np.pi * counts / 4096)
    # files: trace, summary from the controller's p_u, timing with one row per tick
    t = timing(out)
    assert t["ticks"] == 5001 and t["host_latency"]["n"] > 4900
    assert t["counts"]["misses"] == t["counts"]["lost_telemetry"] + t["counts"]["late_commands"]
    assert t["shutdown"]["safe_acknowledged"] and t["shutdown"]["torque_off_acknowledged"]
    rows = (out / "timing.csv").read_text().splitlines()
    assert len(rows) == 5002 and rows[0].startswith("tick,device_tick")
    assert (out / "timing_histogram.png").stat().st_size > 10_000
    # the controller's and the analysis's model: the bench's parameters (Table I = the virtual plant)
    assert result.model_parameters["bench"]["m_u"] == pytest.approx(0.2112)
    assert result.model_parameters["bench"]["J_a"] == pytest.approx(0.00075)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["E_pi"] == pytest.approx(cosim.summary["E_pi"])
    log = (out / "virtual_bench.log").read_text()
    assert log.index("MODE ARM") < log.index("MODE SAFE (command)") < log.index("MODE TORQUE_OFF (command)")
    assert "WATCHDOG" not in log


# ---------------------------------------------------------------------------- faults
@realtime(stall_ms=10)
def test_one_percent_drops_complete_and_are_counted(fmu_dir, tmp_path):
    result, out = hil(tmp_path, 4.0, "drops", {**LOOSE_DEVICE, "drop": 0.01, "seed": 3}, LOOSE_TIMING)
    assert result.status == "completed", result.error
    t = timing(out)
    dropped = t["virtual_bench"]["link"]["dropped"]
    assert dropped > 5
    # every lost telemetry frame is a tick gap in the trace; a dropped ACK is no tick
    gaps = result.signal("bench.gap")
    assert t["counts"]["lost_telemetry"] == int(gaps.sum()) > 0
    assert t["counts"]["lost_telemetry"] <= dropped
    assert t["link"]["crc_errors"] == 0


@realtime(stall_ms=10)
def test_corruption_is_rejected_by_crc_and_counted(fmu_dir, tmp_path):
    result, out = hil(tmp_path, 4.0, "corrupt", {**LOOSE_DEVICE, "corrupt": 0.01, "seed": 5}, LOOSE_TIMING)
    assert result.status == "completed", result.error
    t = timing(out)
    corrupted = t["virtual_bench"]["link"]["corrupted"]
    assert corrupted > 5
    rejected = t["link"]["rejected"]
    assert rejected["crc"] > 0
    # each corrupted frame the host read is rejected (a byte turned 0x00 splits it into two rejects);
    # none gets through. The bench sends on until it is stopped, after the host closed the port: at
    # most `unread` frames (sent less decoded less rejected) were never read (so rejects can be fewer than corruptions)
    bench = t["virtual_bench"]["link"]
    unread = max(0, bench["sent"] - bench["dropped"] - t["link"]["frames_ok"] - t["link"]["resyncs"])
    assert corrupted - unread <= t["link"]["resyncs"] <= 2 * corrupted, (corrupted, unread, t["link"])
    assert t["counts"]["lost_telemetry"] <= corrupted


@realtime(stall_ms=10, attempts=5)
def test_stall_ends_run_with_named_error(fmu_dir, tmp_path):
    """The device stops sending after 0.1 s: the host ends the run after ``link_timeout`` of silence
    with a named error, and the device is in SAFE at once: the host's safe command (the link still
    works host -> device) arrives before the device's own watchdog.

    Why a 20 ms link timeout here, not the default 6 ms (3 periods): the limit is a setting and the
    code the same for any value, but a machine stop as long as the timeout is, to the host, a
    silent link, and ends the run before the fault. A shared VM stops for 6-8 ms several times a
    second, so a 6 ms test would measure the machine. 20 ms, not LOOSE_TIMING's 40: the host's
    limit must come before the device's 50 ms watchdog, which would otherwise race it."""
    result, out = hil(tmp_path, 2.0, "stall", {**LOOSE_DEVICE, "stall_after": 0.1}, STALL_TIMING)
    assert result.status == "failed"
    assert "link lost: no bytes for" in result.error and "(10 periods)" in result.error, result.error
    t = timing(out)
    assert t["link_lost"]["cause"] == "silent"
    assert 20.0 <= t["link_lost"]["ms_since_last_byte"] < 24.0
    # the bench stops sending at its first tick 0.1 s or more after ARM, on its clock; the tick before
    # woke less than a period plus this test's 10 ms of lateness before that one
    since_arm = device_seconds_since_arm(out)
    assert 0.1 - PERIOD - 0.010 < since_arm < 0.1 + US, since_arm
    device_s = device_seconds(out)  # the run's t counts ticks, and leads the span by less than a period (see the reboot test)
    assert 0.07 < result.time[-1] < device_s + PERIOD, (result.time[-1], device_s)
    assert run_json(out)["status"] == "failed" and "link lost" in run_json(out)["error"]
    log = (out / "virtual_bench.log").read_text()
    stall = log.index("FAULT stall")
    assert "MODE SAFE" in log[stall:] and "MODE TORQUE_OFF" in log[stall:]
    assert "watchdog" not in log[stall:].lower(), log[stall:]


@realtime(stall_ms=10, attempts=5)
def test_disconnect_ends_run_within_10ms_with_partial_results(fmu_dir, tmp_path):
    """The bench closes its pty and exits 0.3 s after ARM. The host learns it from the port (EIO:
    "the port was closed") within 10 ms of the last byte, long before its link timeout, and every
    tick up to then is on disk.

    Why LOOSE_TIMING's 40 ms link timeout (see the stall test): on the default 6 ms, a machine stop
    before the disconnect ends the run as a silent link first."""
    result, out = hil(tmp_path, 5.0, "disconnect", {**LOOSE_DEVICE, "disconnect_after": 0.3}, LOOSE_TIMING)
    assert result.status == "failed"
    assert "link lost: the port was closed" in result.error, result.error
    t = timing(out)
    assert t["link_lost"]["cause"] == "closed" and t["link_lost"]["ms_since_last_byte"] < 10.0, t["link_lost"]
    # the last telemetry is the bench's last tick before 0.3 s after ARM, on its clock (see the stall test)
    since_arm = device_seconds_since_arm(out)
    assert 0.3 - PERIOD - 0.010 < since_arm < 0.3 + US, since_arm
    # the partial results: a trace row per tick of the run and one at t = 0, the last of them the device's last telemetry
    rows = (out / "trace.csv").read_text().splitlines()
    assert len(rows) - 1 == result.rows == result.ticks + 1 > 100, (len(rows), result.rows, result.ticks)
    assert float(rows[-1].split(",")[0]) == pytest.approx(result.time[-1])
    assert run_json(out)["failed_component"]["component"] == "bench"
    assert not t["shutdown"].get("torque_off_acknowledged")  # nobody there to answer


@realtime(stall_ms=10)
def test_device_reboot_is_a_named_error(fmu_dir, tmp_path):
    result, out = hil(tmp_path, 5.0, "reboot", {**LOOSE_DEVICE, "reboot_after": 1.0}, LOOSE_TIMING)
    assert result.status == "failed"
    assert "the device rebooted" in result.error
    # the reboot comes 1 s after arming on the device's clock; the run's t counts the device's ticks,
    # which fall behind its clock by each overrun (the virtual bench re-anchors its 2 ms deadlines
    # instead of catching up: hil/virtual_bench/pacing.py), so t at the reboot can fall short of 1 s.
    # t can also lead the clock's span by less than a period: a telemetry is stamped when the bench
    # wakes, so a first tick that woke late shortens the span (by its lateness,
    # under a period: a later one would be an overrun, which re-anchors the clock)
    since_arm = device_seconds_since_arm(out)  # the last telemetry before the reboot (see the stall test)
    assert 1.0 - PERIOD - 0.010 < since_arm < 1.0 + US, since_arm
    device_s = device_seconds(out)
    assert 0.9 < result.time[-1] < device_s + PERIOD, (result.time[-1], device_s)


def test_version_mismatch_refused_at_handshake(fmu_dir, tmp_path):
    result, out = hil(tmp_path, 5.0, "version", {"protocol_version": PROTOCOL_VERSION + 1})
    assert result.status == "failed" and result.ticks == 0
    v = PROTOCOL_VERSION
    assert f"protocol version mismatch: the device speaks version {v + 1}, this host version {v}" in result.error
    assert run_json(out)["failed_component"]["function"] == "handshake"


@realtime(stall_ms=10)
def test_out_of_range_servo_is_a_named_error(fmu_dir, tmp_path):
    result, _ = hil(tmp_path, 5.0, "servo", {**LOOSE_DEVICE, "bad_servo_after": 0.5}, LOOSE_TIMING)
    assert result.status == "failed" and "outside 0..1023" in result.error


def cli_run_one_second_in(out: Path, timing: dict) -> subprocess.Popen:
    """A real `python -m pysim run` child of hil_virtual.toml (20 s, the device's watchdog at 25
    periods, the host's ``bench.timing`` as given), returned once its trace on disk passes 1 s."""
    overrides = ["--set", "bench.virtual={manifold = {q_u = 0.39269908169872414, p_u = 0.0, I = 10.0}, watchdog_ticks = 25}",
                 "--set", "bench.timing={" + ", ".join(f"{k} = {v}" for k, v in timing.items()) + "}"]
    # Ctrl-C as a terminal delivers it: a shell's background job (`pytest &` in a script) inherits SIGINT
    # ignored, and Python then keeps ignoring it (the child would run its 20 s out, deaf to
    # the Ctrl-C under test); exec resets a handled signal to its default, so the child starts as from a terminal
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "pysim", "run", str(SCENARIO), "--stop-time", "20", "--out", str(out),
                                 "--no-plots", *overrides], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env={**os.environ, "PYTHONPATH": str(ROOT)})
    finally:
        signal.signal(signal.SIGINT, saved)
    trace = out / "trace.csv"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and proc.poll() is None:
        if rows_in(trace) >= 500:  # ~1 s into the run
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.stdout.read()
    return proc


# ---------------------------------------------------------------------------- stopping safely
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@realtime(stall_ms=10)
def test_interrupt_sends_legs_straight_then_torque_off(fmu_dir, tmp_path, sig):
    """A real `python -m pysim run` child, interrupted mid-run: the bench's own log shows SAFE
    (legs straight) by command, then TORQUE_OFF by command, and the run folder says interrupted."""
    out = tmp_path / "run"
    proc = cli_run_one_second_in(out, LOOSE_TIMING)
    proc.send_signal(sig)
    text, _ = proc.communicate(timeout=30)
    assert run_json(out)["status"] == "interrupted", text
    log = (out / "virtual_bench.log").read_text()
    arm = log.index("MODE ARM")
    safe = log.index("MODE SAFE (command): legs straight", arm)
    off = log.index("MODE TORQUE_OFF (command)", safe)
    assert "WATCHDOG" not in log[:off]
    t = timing(out)
    assert t["shutdown"]["safe_acknowledged"] and t["shutdown"]["torque_off_acknowledged"]
    assert t["shutdown"]["legs_straight_after_s"] is not None


def test_a_frozen_host_trips_the_device_watchdog_named_with_its_own_count(fmu_dir, tmp_path):
    """A `python -m pysim run` child stopped (SIGSTOP) for 0.2 s mid-run: the device's watchdog (25
    periods here) trips, and the run fails naming the watchdog with the count the device's INFO gave,
    its trace so far on disk. The host's own limits are set wider than the freeze, so that it is the
    device that acts."""
    out = tmp_path / "run"
    proc = cli_run_one_second_in(out, {"max_consecutive_misses": 500, "link_timeout": 2.0})
    trace = out / "trace.csv"
    proc.send_signal(signal.SIGSTOP)
    time.sleep(0.2)
    proc.send_signal(signal.SIGCONT)
    text, _ = proc.communicate(timeout=30)
    run = run_json(out)
    assert run["status"] == "failed", text
    assert "its watchdog tripped (no valid command for 25 periods)" in run["error"], run["error"]
    assert len(trace.read_text().splitlines()) > 500
    assert "WATCHDOG tripped" in (out / "virtual_bench.log").read_text()


def test_a_stopped_stand_in_is_named_in_the_run_warnings(fmu_dir, tmp_path):
    """The virtual bench stopped (SIGSTOP) for 60 ms mid-run, as a stop of this machine stops it: the
    host's limits are set wider, so the run completes, and its warnings (printed by the CLI, kept in
    run.json) say that the bench's own clock ran that late: the machine's doing, not the link's."""
    thread = freeze_child("hil.virtual_bench", tmp_path / "frozen" / "trace.csv", rows=200, seconds=0.06)  # 0.4 s into the run
    try:
        result, out = hil(tmp_path, 1.5, "frozen", LOOSE_DEVICE | {"watchdog_ticks": 100},
                          {"max_consecutive_misses": 100, "link_timeout": 0.5})
    finally:
        thread.join()
    assert result.status == "completed", result.error
    said = [w for w in result.warnings if "virtual bench's own clock woke up to" in w]
    assert len(said) == 1 and said[0].startswith("component 'bench': "), result.warnings
    late = float(said[0].split(" up to ")[1].split(" ms")[0])
    assert 55 <= late < 1000, said  # the 60 ms stop (a machine stop can only add to it)
    assert said[0] in run_json(out)["warnings"]
    assert timing(out)["virtual_bench"]["period_error"]["max_us"] == pytest.approx(late * 1e3, abs=50)


def test_virtual_bench_ends_when_the_host_is_killed(fmu_dir, tmp_path):
    """A host killed with SIGKILL (no close(), no cleanup) leaves no virtual bench running."""
    pid_file = tmp_path / "bench.pid"
    code = ("import sys, time; from hil.virtual_bench import spawn; b = spawn(); "
            f"open({str(pid_file)!r}, 'w').write(str(b.proc.pid)); time.sleep(60)")
    host = subprocess.Popen([sys.executable, "-c", code], env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + 30
    while not (pid_file.exists() and pid_file.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    bench_pid = int(pid_file.read_text())
    assert Path(f"/proc/{bench_pid}").exists()
    host.kill()
    host.wait()
    deadline = time.monotonic() + 10
    while Path(f"/proc/{bench_pid}").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    # gone, or a zombie waiting for init to reap it
    alive = Path(f"/proc/{bench_pid}/stat").exists() and Path(f"/proc/{bench_pid}/stat").read_text().split()[2] != "Z"
    assert not alive


@pytest.mark.bench
def test_hil_benchmark_prints_figures(fmu_dir):
    """benchmarks/bench_hil.py keeps working (0.5 s, no baseline; no timing asserted)."""
    proc = subprocess.run([sys.executable, "benchmarks/bench_hil.py", "-n", "0.5", "--no-baseline"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr
    for line in ("device period error (bench's pacer)", "host latency (arrival -> command)", "missed deadlines"):
        assert line in proc.stdout, proc.stdout
    assert "completed (250 ticks)" in proc.stdout
