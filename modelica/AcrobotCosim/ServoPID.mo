within AcrobotCosim;
model ServoPID "Position servo like the Dynamixel RX-24F: PID on the hip angle, filtered derivative, back-calculation anti-windup, torque saturation"
  parameter Real k_p(unit="N.m/rad", min=0) = 5.0 "Proportional gain";
  parameter Real k_i(unit="N.m/(rad.s)", min=0) = 20.0 "Integral gain";
  parameter Real k_d(unit="N.m.s/rad", min=0) = 0.1 "Derivative gain";
  parameter Real T_d(unit="s", min=1e-6) = 0.004 "Time constant of the first-order filter on the derivative";
  parameter Real T_t(unit="s", min=1e-6) = 0.05 "Anti-windup tracking time constant (back-calculation)";
  parameter Real tau_max(unit="N.m", min=0) = 2.6 "Torque limit (RX-24F stall torque at 12 V)";
  input Real q_ref(unit="rad") "Hip angle setpoint";
  input Real q_meas(unit="rad") "Measured hip angle";
  output Real tau(unit="N.m") "Saturated hip torque";
protected
  Real e(unit="rad") "Tracking error";
  Real x_d(unit="rad") "Derivative filter state (low-passed error)";
  Real I_tau(unit="N.m", start=0, fixed=true) "Integral term";
  Real u(unit="N.m") "Unsaturated PID output";
initial equation
  x_d = q_ref - q_meas;
equation
  e = q_ref - q_meas;
  der(x_d) = (e - x_d)/T_d;
  u = k_p*e + I_tau + k_d*(e - x_d)/T_d;
  tau = max(-tau_max, min(tau_max, u));
  der(I_tau) = k_i*e + (tau - u)/T_t;
end ServoPID;
