"""``python -m pysim.cosim.native build``: compile the native stepping core (setup.sh runs this)."""

from __future__ import annotations

import sys

from fmus.build import BuildError
from pysim.cosim.native import build


def main(argv: list[str]) -> int:
    if argv != ["build"]:
        print("usage: python -m pysim.cosim.native build", file=sys.stderr)
        return 2
    try:
        print(build())
    except BuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
