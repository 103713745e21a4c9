"""``python -m hil.bridge interface [PATH]``: write the bench component's modelDescription.xml
(its interface, for ``interface = ...`` in a system file); without PATH, to stdout."""

from __future__ import annotations

import sys
from pathlib import Path

from .interface import model_description_xml


def main(argv: list[str]) -> int:
    if not argv or argv[0] != "interface" or len(argv) > 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    text = model_description_xml()
    if len(argv) == 2:
        Path(argv[1]).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
