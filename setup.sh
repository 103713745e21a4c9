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
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
.venv/bin/python -m fmus build
.venv/bin/python -m pysim.cosim.native build
if [ "${1:-}" != "--no-run" ]; then
    .venv/bin/python -m pysim run scenarios/fig5_injection.toml --out results/fig5_injection
fi
