"""The VHC/ICPM method (Kant and Mukherjee): orbital stabilization of a plant with one passive joint.

A method package, not a plant family: it knows no particular robot. A plant family provides a
:class:`~pysim.icpm.plant.MechanicalPlant` (mass matrix and bias forces in Python) and binds the
generic blocks to it with one-line subclasses (see ``pysim/cartpendulum`` and ``pysim/tiptoebot``).
The engine (``pysim/cosim``) never imports this package; this package never imports ``pysim.acrobot``.

- :mod:`pysim.icpm.plant`: the plant protocol and the partition of eq. (3) (A, B, C, D);
- :mod:`pysim.icpm.constraint`: VHCs rho = q1 - Phi(q2) (linear or sine);
- :mod:`pysim.icpm.vhc`: the continuous controller u_c of eq. (9);
- :mod:`pysim.icpm.section`: a Poincare section as an event on a signal, crossings interpolated;
- :mod:`pysim.icpm.impulse`: I(k) = K e(k) realized by the high-gain law (33);
- :mod:`pysim.icpm.linearize`: A, B of the Poincare map by running the co-simulation, LQR gain K;
- :mod:`pysim.icpm.analysis`: the [analysis] processor (||e(k)||, convergence rate, rho);
- :mod:`pysim.icpm.continuous`: the continuous-time map (scipy), the reference for the co-simulated one.
"""
