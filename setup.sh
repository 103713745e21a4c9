#!/usr/bin/env bash
# Set up everything on a fresh machine and run the main job:
#   .venv with the pinned dependencies, the FMUs built from modelica/, and the Fig. 5
#   co-simulation (results and plots in results/fig5_injection).
set -euo pipefail
cd "$(dirname "$0")"
PYTHON=${PYTHON:-python3.11}
if ! command -v "$PYTHON" >/dev/null; then
    echo "error: $PYTHON not found; install Python 3.11 or set PYTHON=/path/to/python3.11" >&2
    exit 1
fi
if ! command -v cc >/dev/null && ! command -v gcc >/dev/null; then
    echo "error: no C compiler; install one (Debian/Ubuntu: apt-get install gcc)" >&2
    exit 1
fi
# Debian packages: the bench firmware (hil/firmware) and its emulator (hil/emulator) need the AVR
# toolchain and simavr; Ecos (ecospy, the peer engine the tests and benchmarks compare against)
# needs libtbb12.  Installed here when missing and running as root (as CI does), else the command
# is printed.
DEBS="gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev libtbb12"
MISSING=$(for p in $DEBS; do dpkg -s "$p" >/dev/null 2>&1 || printf '%s ' "$p"; done)
if [ -n "$MISSING" ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y $MISSING
    else
        echo "note: the bench firmware, its emulator and Ecos need (as root): apt-get install -y $DEBS" >&2
    fi
fi
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
# Bytecode for the project's own modules, as pip writes it for the installed packages: where
# PYTHONDONTWRITEBYTECODE=1 is set (as in this machine's shells), Python would otherwise compile
# ~30 of them again on every run (0.17 s of a 0.9 s CLI run, measured).  An edited module is
# simply compiled again in memory (the cache records the source's mtime).
.venv/bin/python -m compileall -q pysim hil fmus >/dev/null
.venv/bin/python -m fmus build --fmi 2,3 --if-stale
.venv/bin/python -m pysim.cosim.native build
if .venv/bin/python -c "import sys; from hil.emulator import emulator_available; sys.exit(bool(emulator_available()))"; then
    .venv/bin/python -m hil.firmware.build && .venv/bin/python -m hil.emulator.build
fi
if [ "${1:-}" != "--no-run" ]; then
    .venv/bin/python -m pysim run scenarios/fig5_injection.toml --out results/fig5_injection --overwrite
fi
