"""The variable-length pendulum family (thesis Ch. 3): the VNHC l = l(theta), theta = atan2(p, q), and
the E_avg analysis of Theorem 2. FMU: modelica/AcrobotCosim/VariableLengthPendulum.mo."""
