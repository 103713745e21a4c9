within AcrobotCosim;
model PointMassAcrobot "The paper's simplified acrobot (eq. 3-5): equal massless links with equal point masses at the tips"
  extends Acrobot(m_u=m, m_a=m, l_u=l, l_a=l, l_cu=l, l_ca=l, J_u=0, J_a=0);
  parameter Real m(unit="kg", min=0) = 0.2 "Mass at the hip and at the leg tip";
  parameter Real l(unit="m", min=0) = 0.15 "Length of each link";
end PointMassAcrobot;
