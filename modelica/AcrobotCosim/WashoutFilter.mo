within AcrobotCosim;
model WashoutFilter "Velocity estimate from measured angles: washout s/(T s + 1) on each angle, as on the SUGAR bench"
  parameter Real T(unit="s", min=1e-6) = 0.01 "Filter time constant: 1/T = 100 rad/s (16 Hz) sits well above the ~1 Hz swing (3.6 deg lag at 1 Hz) and well below the 500 Hz sampling (Nyquist 1571 rad/s), so sample noise is smoothed";
  input Real q_u(unit="rad") "Measured torso angle";
  input Real q_a(unit="rad") "Measured leg angle";
  output Real dq_u(unit="rad/s") "Estimated torso angular velocity";
  output Real dq_a(unit="rad/s") "Estimated leg angular velocity";
protected
  Real x_u(unit="rad") "Low-passed torso angle";
  Real x_a(unit="rad") "Low-passed leg angle";
initial equation
  x_u = q_u;
  x_a = q_a;
equation
  dq_u = (q_u - x_u)/T;
  dq_a = (q_a - x_a)/T;
  der(x_u) = dq_u;
  der(x_a) = dq_a;
end WashoutFilter;
