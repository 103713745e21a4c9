within AcrobotCosim;
model Acrobot "General two-link acrobot (VNHC paper, Sec. V, Fig. 4); defaults are SUGAR's Table I"
  parameter Real m_u(unit="kg", min=0) = 0.2112 "Torso (unactuated link) mass";
  parameter Real m_a(unit="kg", min=0) = 0.1979 "Leg (actuated link) mass";
  parameter Real l_u(unit="m", min=0) = 0.148 "Torso length, bar to hip";
  parameter Real l_a(unit="m", min=0) = 0.145 "Leg length (geometry only, not in the dynamics)";
  parameter Real l_cu(unit="m", min=0) = 0.073 "Bar to torso centre of mass";
  parameter Real l_ca(unit="m", min=0) = 0.083 "Hip to leg centre of mass";
  parameter Real J_u(unit="kg.m2", min=0) = 0.00129 "Torso moment of inertia about its centre of mass";
  parameter Real J_a(unit="kg.m2", min=0) = 0.00075 "Leg moment of inertia about its centre of mass";
  parameter Real g(unit="m/s2", min=0) = 9.81 "Gravitational acceleration";
  parameter Real b_u(unit="N.m.s/rad", min=0) = 0 "Viscous friction at the bar (pivot)";
  parameter Real b_a(unit="N.m.s/rad", min=0) = 0 "Viscous friction at the hip";
  parameter Real c_u(unit="N.m", min=0) = 0 "Coulomb friction torque at the bar (smoothed by tanh)";
  parameter Real c_a(unit="N.m", min=0) = 0 "Coulomb friction torque at the hip (smoothed by tanh)";
  parameter Real v_c(unit="rad/s", min=1e-9) = 0.01 "Velocity scale of the smooth Coulomb term tanh(dq/v_c)";
  input Real tau(unit="N.m") "Hip torque acting on the leg";
  output Real q_u(unit="rad", start=0, fixed=true) "Torso angle from the downward vertical";
  output Real q_a(unit="rad", start=0, fixed=true) "Leg angle relative to the torso";
  output Real dq_u(unit="rad/s", start=0, fixed=true) "Torso angular velocity";
  output Real dq_a(unit="rad/s", start=0, fixed=true) "Leg angular velocity relative to the torso";
  output Real p_u(unit="kg.m2/s") "Conjugate momentum of q_u, first row of M(q) dq";
  output Real p_a(unit="kg.m2/s") "Conjugate momentum of q_a, second row of M(q) dq";
  output Real E(unit="J") "Total mechanical energy, zero hanging at rest";
protected
  Real m11(unit="kg.m2") "Inertia matrix entry (1,1)";
  Real m12(unit="kg.m2") "Inertia matrix entry (1,2)";
  Real m22(unit="kg.m2") "Inertia matrix entry (2,2)";
  Real ddq_u(unit="rad/s2") "Torso angular acceleration";
  Real ddq_a(unit="rad/s2") "Leg angular acceleration";
  Real h_u(unit="N.m") "Coriolis, gravity and friction terms, torso row";
  Real h_a(unit="N.m") "Coriolis, gravity and friction terms, leg row";
equation
  m11 = m_a*l_u^2 + 2*m_a*l_u*l_ca*cos(q_a) + m_a*l_ca^2 + m_u*l_cu^2 + J_u + J_a;
  m12 = m_a*l_ca^2 + m_a*l_u*l_ca*cos(q_a) + J_a;
  m22 = m_a*l_ca^2 + J_a;
  der(q_u) = dq_u;
  der(q_a) = dq_a;
  der(dq_u) = ddq_u;
  der(dq_a) = ddq_a;
  // Lagrange's equations M(q) ddq + C(q, dq) dq + dV/dq = generalized forces
  h_u = -m_a*l_u*l_ca*sin(q_a)*(2*dq_u*dq_a + dq_a^2)
        + g*(m_a*l_ca*sin(q_u + q_a) + (m_a*l_u + m_u*l_cu)*sin(q_u))
        + b_u*dq_u + c_u*tanh(dq_u/v_c);
  h_a = m_a*l_u*l_ca*sin(q_a)*dq_u^2 + g*m_a*l_ca*sin(q_u + q_a)
        + b_a*dq_a + c_a*tanh(dq_a/v_c);
  m11*ddq_u + m12*ddq_a + h_u = 0;
  m12*ddq_u + m22*ddq_a + h_a = tau;
  p_u = m11*dq_u + m12*dq_a;
  p_a = m12*dq_u + m22*dq_a;
  E = 0.5*(dq_u*p_u + dq_a*p_a)
      + g*(m_a*l_ca*(1 - cos(q_u + q_a)) + (m_a*l_u + m_u*l_cu)*(1 - cos(q_u)));
end Acrobot;
