"""``python -m pysim``: see :mod:`pysim.cli`."""

from pysim.cli import main

main()
