"""The co-simulation engine: system files, the component protocol, FMU and Python components,
the fixed-step master, run folders.

Nothing in here knows about a plant family; it runs FMI 1.0, 2.0 and 3.0 FMUs (Co-Simulation,
or Model Exchange integrated by CVode: fmu_me.py, fmu3_me.py, fmu1_me.py; the one dispatch
is fmu_kinds.py), Python blocks and Python components, and hands
[initial] and [analysis] to the classes a system file names."""
