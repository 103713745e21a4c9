"""acrobot-cosim's Python side: the co-simulation engine (pysim.cosim), plant families
(pysim.acrobot, ...), and the API a script or a batch worker uses::

    import pysim
    system = pysim.load("scenarios/fig5_injection.toml", overrides={"plant.b_u": 1e-4})
    result = pysim.simulate(system)            # out=None: nothing written
    result.status, result.summary, result.signal("plant.q_u"), result.to_pandas()

    with pysim.start(system) as sim:           # the same run, stepwise (docs/stepwise.md)
        sim.advance(to=1.0); sim.set("controller.I", 5.0); sim.step(250); sim.get("plant.q_u")
"""

from pysim.api import Result, System, load, simulate
from pysim.cosim.errors import BlockError, ComponentError, RunFolderError, RunInterrupted, SystemFileError
from pysim.cosim.run_folder import folder_status
from pysim.simulation import Simulation, start

__all__ = ["load", "simulate", "start", "Simulation", "Result", "System", "folder_status", "SystemFileError", "ComponentError",
           "BlockError", "RunFolderError", "RunInterrupted"]
