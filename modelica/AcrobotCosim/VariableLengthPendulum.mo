within AcrobotCosim;
model VariableLengthPendulum "Point mass on a rod of commanded length (thesis Ch. 3): states angle q, angular momentum p and the length actuator's state"
  parameter Real m(unit="kg", min=1e-9) = 1 "Point mass";
  parameter Real g(unit="m/s2", min=0) = 9.81 "Gravitational acceleration";
  parameter Real T_l(unit="s", min=0) = 0.02 "Length servo time constant: dl/dt = (l_cmd - l)/T_l; T_l = 0 is the ideal actuator (l = l_cmd)";
  parameter Real l_min(unit="m", min=1e-6) = 0.05 "Shortest length the actuator reaches (the command is clipped to [l_min, l_max])";
  parameter Real l_max(unit="m", min=1e-6) = 10 "Longest length the actuator reaches";
  input Real l_cmd(unit="m", start=1) "Commanded length";
  output Real q(unit="rad", start=0, fixed=true) "Angle from the downward vertical";
  output Real p(unit="kg.m2/s", start=0, fixed=true) "Angular momentum about the pivot, m l^2 dq/dt (continuous while the length moves)";
  output Real l(unit="m") "Actual length";
  output Real dq(unit="rad/s") "Angular velocity p/(m l^2)";
  output Real dl(unit="m/s") "Length rate (zero for the ideal actuator, whose length jumps with the command)";
  output Real E(unit="J") "Swing energy at the current length, p^2/(2 m l^2) + m g l (1 - cos q) (the actuator's radial work is not in it)";
  output Real l_servo(unit="m", start=1, fixed=true) "First-order servo state: set its start to the initial length (unused when T_l = 0)";
protected
  Real l_c(unit="m") "Command clipped to the actuator's range";
equation
  l_c = min(l_max, max(l_min, l_cmd));
  dl = if T_l > 0 then (l_c - l_servo)/T_l else 0;
  der(l_servo) = dl;
  l = if T_l > 0 then l_servo else l_c;
  dq = p/(m*l^2);
  der(q) = dq;
  // radial motion exerts no torque about the pivot: only gravity changes p
  der(p) = -m*g*l*sin(q);
  E = p^2/(2*m*l^2) + m*g*l*(1 - cos(q));
end VariableLengthPendulum;
