"""Fuzz the HIL protocol decoder with >= 1e6 random and mutated frames and print the counts,
for the CRC-32 the protocol uses and, side by side, a CRC-16/CCITT framing as the baseline.

    python benchmarks/fuzz_protocol.py [-n 1000000] [--seed 1] [--no-crc16]

Also prints the exhaustive count of undetected 1-3 bit errors in unstuffed frames of every size
the protocol has (the CRC's own guarantee, before COBS)."""

from __future__ import annotations

import argparse
import json
import time

from hil.protocol import FRAME_SIZES, fuzz


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-n", type=int, default=1_000_000, help="trials (default 1e6)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-crc16", action="store_true", help="skip the CRC-16 baseline")
    args = ap.parse_args()
    print("exhaustive 1-3 bit errors undetected (unstuffed frame, CRC included):")
    for t, size in sorted(FRAME_SIZES.items()):
        print(f"  {t.name:9s} {size:2d} B: CRC-32 {fuzz.undetected_bit_errors(size):d}, "
              f"CRC-16/CCITT {fuzz.undetected_bit_errors(size - 2, crc_bits=16):d}")
    for bits in (32,) if args.no_crc16 else (32, 16):
        t0 = time.perf_counter()
        report = fuzz.run(args.n, seed=args.seed, crc_bits=bits)
        dt = time.perf_counter() - t0
        print(f"\nCRC-{bits}: {args.n} trials in {dt:.1f} s ({dt / args.n * 1e6:.1f} us/trial)")
        print(f"  {'mutation':9s} {'trials':>8s} {'accepted':>9s}")
        for kind, c in report["per_kind"].items():
            print(f"  {kind:9s} {c['trials']:8d} {c['accepted']:9d}")
        if bits == 32:
            print(f"  crashes {report['crashes']}, resync failures {report['resync_failed']}")
            print(f"  decoder: {json.dumps(report['decoder'])}")


if __name__ == "__main__":
    main()
