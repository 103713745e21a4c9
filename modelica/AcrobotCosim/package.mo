within ;
package AcrobotCosim "Acrobot co-simulation models: plant, hip servo and velocity estimator"
  annotation(Documentation(info="Plain Modelica (no Modelica Standard Library). Each class becomes an FMI 2.0 co-simulation FMU with `python -m fmus build`."));
end AcrobotCosim;
