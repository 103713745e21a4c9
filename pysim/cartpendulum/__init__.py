"""The cart-pendulum plant family (Kant and Mukherjee, Sec. 4): its model in Python and the ICPM blocks
bound to it. FMU: modelica/AcrobotCosim/CartPendulum.mo."""
