within AcrobotCosim;
model CartPendulum "Inverted pendulum on a cart (Kant and Mukherjee, Sec. 4, eq. 36): theta = 0 upright, counter-clockwise positive; defaults m_c = m_p = l = 1 as in the paper"
  parameter Real m_c(unit="kg", min=0) = 1 "Cart mass";
  parameter Real m_p(unit="kg", min=1e-9) = 1 "Pendulum mass (a point mass at the rod's end)";
  parameter Real l(unit="m", min=1e-9) = 1 "Pendulum length, pivot to point mass";
  parameter Real g(unit="m/s2", min=0) = 9.81 "Gravitational acceleration (eq. 36 keeps g; the printed A matrix fits 9.81, see docs/icpm.md)";
  parameter Real b_x(unit="N.s/m", min=0) = 0 "Viscous friction of the cart (the paper's cart is frictionless)";
  input Real u(unit="N") "Horizontal force on the cart";
  output Real x(unit="m", start=0, fixed=true) "Cart position";
  output Real theta(unit="rad", start=0, fixed=true) "Pendulum angle from the upward vertical (theta = 0 upright)";
  output Real dx(unit="m/s", start=0, fixed=true) "Cart velocity";
  output Real dtheta(unit="rad/s", start=0, fixed=true) "Pendulum angular velocity";
  output Real E(unit="J") "Total mechanical energy, zero at rest upright: kinetic + m_p g l (cos(theta) - 1)";
protected
  Real ddx(unit="m/s2") "Cart acceleration";
  Real ddtheta(unit="rad/s2") "Pendulum angular acceleration";
equation
  der(x) = dx;
  der(theta) = dtheta;
  der(dx) = ddx;
  der(dtheta) = ddtheta;
  // eq. (36) with the masses and length kept: the point mass sits at (x + l sin(theta), l cos(theta))
  (m_c + m_p)*ddx + m_p*l*cos(theta)*ddtheta - m_p*l*sin(theta)*dtheta^2 + b_x*dx = u;
  m_p*l*cos(theta)*ddx + m_p*l^2*ddtheta - m_p*g*l*sin(theta) = 0;
  E = 0.5*(m_c + m_p)*dx^2 + m_p*l*cos(theta)*dx*dtheta + 0.5*m_p*l^2*dtheta^2 + m_p*g*l*(cos(theta) - 1);
end CartPendulum;
