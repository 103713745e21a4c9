within AcrobotCosim;
model Tiptoebot "Three-link tiptoebot (Kant and Mukherjee, Sec. 5, eq. 45): lumped parameters of Table 1; toe passive, knee tau2 and hip tau3 active"
  parameter Real alpha1(unit="kg.m2", min=0) = 0.386 "Lumped inertia alpha_1 (Table 1)";
  parameter Real alpha2(unit="kg.m2", min=0) = 0.217 "Lumped inertia alpha_2 (Table 1)";
  parameter Real alpha3(unit="kg.m2", min=1e-9) = 0.247 "Lumped inertia alpha_3 (Table 1)";
  parameter Real alpha4(unit="kg.m2") = 0.065 "Lumped inertia alpha_4 (Table 1), couples links 1-2";
  parameter Real alpha5(unit="kg.m2") = 0.054 "Lumped inertia alpha_5 (Table 1), couples links 2-3";
  parameter Real alpha6(unit="kg.m2") = 0.104 "Lumped inertia alpha_6 (Table 1), couples links 1-3";
  parameter Real beta1(unit="N.m") = 4.307 "Lumped gravity coefficient beta_1 (Table 1)";
  parameter Real beta2(unit="N.m") = 1.102 "Lumped gravity coefficient beta_2 (Table 1)";
  parameter Real beta3(unit="N.m") = 1.764 "Lumped gravity coefficient beta_3 (Table 1)";
  input Real tau2(unit="N.m") "Knee torque (counter-clockwise positive), acts on theta2";
  input Real tau3(unit="N.m") "Hip torque (counter-clockwise positive), acts on theta3";
  output Real theta1(unit="rad", start=0, fixed=true) "Lower leg angle from the upward vertical (passive toe joint)";
  output Real theta2(unit="rad", start=0, fixed=true) "Upper leg angle relative to the lower leg (knee)";
  output Real theta3(unit="rad", start=0, fixed=true) "Torso angle relative to the upper leg (hip)";
  output Real dtheta1(unit="rad/s", start=0, fixed=true) "Toe joint angular velocity";
  output Real dtheta2(unit="rad/s", start=0, fixed=true) "Knee angular velocity";
  output Real dtheta3(unit="rad/s", start=0, fixed=true) "Hip angular velocity";
  output Real E(unit="J") "Total mechanical energy: kinetic + F of eq. (45) (F is the potential energy; maximal upright)";
protected
  // Mass matrix in the order (theta1, theta2, theta3): m11 is the paper's M22, (m12, m13) its M12, m22..m33 its M11
  Real m11(unit="kg.m2");
  Real m12(unit="kg.m2");
  Real m13(unit="kg.m2");
  Real m22(unit="kg.m2");
  Real m23(unit="kg.m2");
  Real m33(unit="kg.m2");
  Real dm11(unit="kg.m2/s") "Time derivative of m11";
  Real dm12(unit="kg.m2/s");
  Real dm13(unit="kg.m2/s");
  Real dm22(unit="kg.m2/s");
  Real dm23(unit="kg.m2/s");
  Real T2(unit="J") "Partial derivative of the kinetic energy with respect to theta2";
  Real T3(unit="J") "Partial derivative of the kinetic energy with respect to theta3";
  Real s2(unit="1");
  Real s3(unit="1");
  Real s23(unit="1");
  Real ddtheta1(unit="rad/s2");
  Real ddtheta2(unit="rad/s2");
  Real ddtheta3(unit="rad/s2");
equation
  m11 = alpha1 + alpha2 + alpha3 + 2*(alpha4*cos(theta2) + alpha5*cos(theta3) + alpha6*cos(theta2 + theta3));
  m12 = alpha2 + alpha3 + alpha4*cos(theta2) + 2*alpha5*cos(theta3) + alpha6*cos(theta2 + theta3);
  m13 = alpha3 + alpha5*cos(theta3) + alpha6*cos(theta2 + theta3);
  m22 = alpha2 + alpha3 + 2*alpha5*cos(theta3);
  m23 = alpha3 + alpha5*cos(theta3);
  m33 = alpha3;
  s2 = sin(theta2);
  s3 = sin(theta3);
  s23 = sin(theta2 + theta3);
  // dM/dt = dM/dtheta2 * dtheta2 + dM/dtheta3 * dtheta3 (M depends on theta2 and theta3 only)
  dm11 = -2*(alpha4*s2 + alpha6*s23)*dtheta2 - 2*(alpha5*s3 + alpha6*s23)*dtheta3;
  dm12 = -(alpha4*s2 + alpha6*s23)*dtheta2 - (2*alpha5*s3 + alpha6*s23)*dtheta3;
  dm13 = -alpha6*s23*dtheta2 - (alpha5*s3 + alpha6*s23)*dtheta3;
  dm22 = -2*alpha5*s3*dtheta3;
  dm23 = -alpha5*s3*dtheta3;
  // dT/dtheta_i = 1/2 dq' (dM/dtheta_i) dq
  T2 = -(alpha4*s2 + alpha6*s23)*dtheta1^2 - (alpha4*s2 + alpha6*s23)*dtheta1*dtheta2 - alpha6*s23*dtheta1*dtheta3;
  T3 = -(alpha5*s3 + alpha6*s23)*dtheta1^2 - (2*alpha5*s3 + alpha6*s23)*dtheta1*dtheta2
       - (alpha5*s3 + alpha6*s23)*dtheta1*dtheta3 - alpha5*s3*dtheta2^2 - alpha5*s3*dtheta2*dtheta3;
  der(theta1) = dtheta1;
  der(theta2) = dtheta2;
  der(theta3) = dtheta3;
  der(dtheta1) = ddtheta1;
  der(dtheta2) = ddtheta2;
  der(dtheta3) = ddtheta3;
  // Lagrange: d/dt(M dq) - dT/dq + dF/dq = (0, tau2, tau3)
  m11*ddtheta1 + m12*ddtheta2 + m13*ddtheta3 + dm11*dtheta1 + dm12*dtheta2 + dm13*dtheta3
    - beta1*sin(theta1) - beta2*sin(theta1 + theta2) - beta3*sin(theta1 + theta2 + theta3) = 0;
  m12*ddtheta1 + m22*ddtheta2 + m23*ddtheta3 + dm12*dtheta1 + dm22*dtheta2 + dm23*dtheta3 - T2
    - beta2*sin(theta1 + theta2) - beta3*sin(theta1 + theta2 + theta3) = tau2;
  m13*ddtheta1 + m23*ddtheta2 + m33*ddtheta3 + dm13*dtheta1 + dm23*dtheta2 - T3
    - beta3*sin(theta1 + theta2 + theta3) = tau3;
  E = 0.5*(m11*dtheta1^2 + m22*dtheta2^2 + m33*dtheta3^2) + m12*dtheta1*dtheta2 + m13*dtheta1*dtheta3 + m23*dtheta2*dtheta3
      + beta1*cos(theta1) + beta2*cos(theta1 + theta2) + beta3*cos(theta1 + theta2 + theta3);
end Tiptoebot;
