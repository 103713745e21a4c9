"""Command line of the virtual bench: every setting of BenchConfig and Faults as an option."""

from __future__ import annotations

import argparse
import logging
import math
import re
import sys
from pathlib import Path

from .config import BenchConfig, Faults


def parser() -> argparse.ArgumentParser:
    d, f = BenchConfig(), Faults()
    ap = argparse.ArgumentParser(prog="python -m hil.virtual_bench", description="The SUGAR bench's virtual twin on a "
                                 "pseudo-terminal: prints the pty path on the first line of stdout, logs mode changes and "
                                 "faults to stderr.")
    ap.add_argument("--link", type=Path, help="also make this symlink to the pty (removed at exit)")
    ap.add_argument("--log-file", type=Path, help="log here as well as to stderr")
    ap.add_argument("--duration", type=float, help="exit after this many seconds (default: run until SIGTERM/SIGINT)")
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--realtime-priority", type=int, default=d.realtime_priority,
                    help=f"SCHED_FIFO priority if permitted, 0 = off (default {d.realtime_priority})")
    g = ap.add_argument_group("device and physics")
    g.add_argument("--period", type=float, default=d.period, help=f"device tick [s] (default {d.period})")
    g.add_argument("--baud", type=int, default=d.baud,
                   help="emulate a UART's wire time at this rate, both ways (default 0: the pty's own speed)")
    g.add_argument("--inner-step", type=float, default=d.inner_step, help=f"servo + plant step [s] (default {d.inner_step})")
    g.add_argument("--encoder-cpr", type=int, default=d.encoder_cpr,
                   help=f"encoder counts per revolution (default {d.encoder_cpr})")
    g.add_argument("--encoder-offset", type=int, default=d.encoder_offset, help="raw count at q_u = 0 (default 0)")
    g.add_argument("--encoder-noise", type=float, default=d.encoder_noise, help="bar angle noise std [counts] (default 0)")
    g.add_argument("--servo-noise", type=float, default=d.servo_noise, help="hip angle noise std [servo counts] (default 0)")
    g.add_argument("--servo-dead-time", type=float, default=d.servo_dead_time, help="goal-to-servo delay [s] (default 0)")
    g.add_argument("--pivot-viscous", type=float, default=d.pivot_viscous, help="pivot friction b_u [N m s/rad] (default 0)")
    g.add_argument("--pivot-coulomb", type=float, default=d.pivot_coulomb, help="pivot friction c_u [N m] (default 0)")
    for name in ("q_u", "q_a", "dq_u", "dq_a"):
        g.add_argument(f"--{name.replace('_', '-')}", type=float, dest=name, help=f"Acrobot start value {name} (default 0)")
    g.add_argument("--no-hold", action="store_true", help="let the plant move before the first ARM (default: held at its start)")
    g.add_argument("--watchdog-ticks", type=int, default=d.watchdog_ticks,
                   help=f"periods without a command -> SAFE (default {d.watchdog_ticks})")
    g.add_argument("--torque-off-delay", type=float, default=d.torque_off_delay,
                   help=f"SAFE without host frames -> TORQUE_OFF [s] (default {d.torque_off_delay})")
    h = ap.add_argument_group("faults (times in s after the first ARM)")
    h.add_argument("--drop", type=float, default=f.drop, help="fraction of device frames dropped")
    h.add_argument("--corrupt", type=float, default=f.corrupt, help="fraction of device frames with a corrupted byte")
    h.add_argument("--latency", type=float, default=f.latency, help="added latency of device frames [s]")
    h.add_argument("--jitter", type=float, default=f.jitter, help="uniform extra latency 0..J [s]")
    h.add_argument("--stall-after", type=float, help="stop sending after T s")
    h.add_argument("--disconnect-after", type=float, help="close the pty and exit after T s")
    h.add_argument("--reboot-after", type=float, help="reboot (torque off, new INFO) after T s")
    h.add_argument("--bad-servo-after", type=float, help="servo positions out of range after T s")
    h.add_argument("--protocol-version", type=int, default=f.version,
                   help=f"protocol version the device speaks (default {f.version})")
    return ap


# (low, high) bounds of the options that have them; None: unbounded on that side
RANGES: dict[str, tuple[float | None, float | None]] = {
    "period": (0.0, None), "inner_step": (0.0, None), "baud": (0, None), "encoder_cpr": (1, None),
    "encoder_noise": (0, None), "servo_noise": (0, None), "servo_dead_time": (0, None), "pivot_viscous": (0, None),
    "pivot_coulomb": (0, None), "watchdog_ticks": (1, 255), "torque_off_delay": (0, None), "duration": (0.0, None),
    "realtime_priority": (0, 99), "drop": (0, 1), "corrupt": (0, 1), "latency": (0, None), "jitter": (0, None),
    "stall_after": (0, None), "disconnect_after": (0, None), "reboot_after": (0, None), "bad_servo_after": (0, None),
    "protocol_version": (0, 255),
}
OPEN_LOW = {"period", "inner_step", "duration"}  # > low, not >= low
DEFAULT_IN_HELP = re.compile(r" [(](default[^)]*)[)]$")  # "... (default 0)" -> "..., default 0" inside a message's (...)


def option_types() -> dict[str, tuple[type, str]]:
    """Each option's type (float, int, or bool for a flag) and help text, read from the parser:
    one list of options."""
    out: dict[str, tuple[type, str]] = {}
    for action in parser()._actions:
        if action.dest in ("help", "link", "log_file"):
            continue
        out[action.dest] = (bool if action.nargs == 0 else (action.type or str), action.help or "")
    return out


def option_problems(values: dict, spell=lambda k: "--" + k.replace("_", "-")) -> list[str]:
    """Every problem of these option values (dest name -> value), unknown names aside: the type
    (a number, an integer, true/false; finite), the range, and the period a whole multiple of the
    inner step.  Why here: the CLI and the bridge's ``virtual = {...}`` table check the same rules,
    so a system file is refused at load for what the bench would refuse (or misread) at its start."""
    types, problems = option_types(), []
    good: dict = {}
    for key, v in values.items():
        if key not in types or v is None:
            continue
        kind, text = types[key]
        what = " (" + DEFAULT_IN_HELP.sub(r", \1", text) + ")" if text else ""
        if kind is bool:
            wrong = None if isinstance(v, bool) else "true or false"
        elif kind is int:
            wrong = None if isinstance(v, int) and not isinstance(v, bool) else "an integer"
        else:
            wrong = None if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else "a finite number"
        if wrong is None and kind is not bool:
            low, high = RANGES.get(key, (None, None))
            if low is not None and (v <= low if key in OPEN_LOW else v < low):
                wrong = f"{'>' if key in OPEN_LOW else '>='} {low:g}"
            elif high is not None and v > high:
                wrong = f"<= {high:g}"
        if wrong is not None:
            problems.append(f"{spell(key)} must be {wrong}, got {v!r}{what}")
            continue
        good[key] = v
    d = BenchConfig()
    period, inner = good.get("period", d.period), good.get("inner_step", d.inner_step)
    if ("period" in good or "inner_step" in good) and period > 0 and inner > 0:
        ratio = period / inner
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            problems.append(f"{spell('period')} {period:g} must be a whole multiple of {spell('inner_step')} {inner:g}")
    return problems


def config_from_args(a: argparse.Namespace) -> BenchConfig:
    problems = option_problems({k: v for k, v in vars(a).items() if k not in ("link", "log_file")})
    if problems:
        raise SystemExit("virtual_bench: " + "; ".join(problems))
    return BenchConfig(
        period=a.period, inner_step=a.inner_step, baud=a.baud, encoder_cpr=a.encoder_cpr, encoder_offset=a.encoder_offset,
        encoder_noise=a.encoder_noise, servo_noise=a.servo_noise, servo_dead_time=a.servo_dead_time,
        pivot_viscous=a.pivot_viscous, pivot_coulomb=a.pivot_coulomb,
        start={k: getattr(a, k) for k in ("q_u", "q_a", "dq_u", "dq_a") if getattr(a, k) is not None},
        hold_until_arm=not a.no_hold, watchdog_ticks=a.watchdog_ticks, torque_off_delay=a.torque_off_delay,
        duration=a.duration, seed=a.seed, realtime_priority=a.realtime_priority,
        faults=Faults(drop=a.drop, corrupt=a.corrupt, latency=a.latency, jitter=a.jitter, stall_after=a.stall_after,
                      disconnect_after=a.disconnect_after, reboot_after=a.reboot_after, bad_servo_after=a.bad_servo_after,
                      version=a.protocol_version),
    )


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    cfg = config_from_args(args)
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if args.log_file:
        handlers.append(logging.FileHandler(args.log_file))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s.%(msecs)03d virtual_bench %(message)s", datefmt="%H:%M:%S",
                        handlers=handlers)
    from .bench import (  # after argument errors: loading FMUs takes time
        VirtualBench,
        install_signal_handlers,
        use_realtime_priority,
    )

    try:
        bench = VirtualBench(cfg, link=args.link)
    except (FileNotFoundError, KeyError) as e:
        print(f"virtual_bench: {e}", file=sys.stderr)
        return 2
    install_signal_handlers(bench)
    use_realtime_priority(cfg.realtime_priority)
    print(bench.path, flush=True)
    try:
        stats = bench.run()
    except Exception as e:  # an FMU error, a pty error: say so; STATS were logged by run()
        logging.getLogger("virtual_bench").exception("FAILED: %s", e)
        return 1
    return 0 if stats["exit"] in ("stopped", "duration reached", "disconnect fault") else 1
