"""The HIL bridge: the SUGAR bench (or its virtual twin) as a co-simulation component.

    [components.bench]
    component = "hil.bridge:BenchComponent"
    parameters = { port = "virtual" }      # or "emulated" (the firmware on simavr), "/dev/ttyACM0", a pty path

See hil/README.md ("Running a HIL session") and hil.bridge.component for the life cycle.
"""

from .component import BenchComponent

__all__ = ["BenchComponent"]
