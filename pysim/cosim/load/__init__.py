"""The system loader's parts, one module per responsibility (pysim.cosim.system is the entry;
its docstring says which module owns what)."""
