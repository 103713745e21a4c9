"""The tiptoebot plant family (Kant and Mukherjee, Sec. 5, eq. 45, Table 1): its model in Python and the
ICPM blocks bound to it. FMU: modelica/AcrobotCosim/Tiptoebot.mo."""
