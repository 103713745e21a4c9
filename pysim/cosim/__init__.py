"""The co-simulation engine: system files, FMU components, Python blocks, the fixed-step master.

Nothing in here knows about acrobots; it runs any FMI 2.0 co-simulation FMUs and blocks."""
