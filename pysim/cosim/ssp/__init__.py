"""SSP (System Structure and Parameterization, 1.0 and 2.0) in and out of the engine.

``reader`` turns an SSP into the system description a TOML file gives, ``include`` puts one
inside a TOML system, ``writer`` exports a system's FMU part; ``values`` (parameter sets, .ssv),
``units`` (unit conversion, linear transformations), ``archive`` and ``xml`` serve them.
The format: docs/ssp.md.
"""

from pysim.cosim.ssp.archive import is_ssp
from pysim.cosim.ssp.include import include
from pysim.cosim.ssp.reader import read_ssp

__all__ = ["is_ssp", "read_ssp", "include"]
