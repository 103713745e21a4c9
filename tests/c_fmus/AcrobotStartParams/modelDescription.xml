<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="AcrobotStartParams" guid="{3f0c8a52-6f1e-4d0b-9a51-2c7d3e8b9f14}"
  description="The general acrobot with other names, its initial state set through start parameters, its own RK4 (hand-written test FMU)"
  generationTool="hand-written (acrobot-cosim tests/c_fmus)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="AcrobotStartParams" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false" />
  <UnitDefinitions>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2" />
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1" />
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2" />
    </Unit>
    <Unit name="kg.m2/s">
      <BaseUnit kg="1" m="2" s="-1" />
    </Unit>
    <Unit name="m">
      <BaseUnit m="1" />
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2" />
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1" />
    </Unit>
    <Unit name="rad/s">
      <BaseUnit rad="1" s="-1" />
    </Unit>
    <Unit name="s">
      <BaseUnit s="1" />
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors, always logged" />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.002" />
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="torso_mass" valueReference="0" description="Torso (unactuated link) mass (m_u)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="0.0" start="0.2112" />
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="leg_mass" valueReference="1" description="Leg (actuated link) mass (m_a)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="0.0" start="0.1979" />
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="torso_length" valueReference="2" description="Torso length, bar to hip (l_u)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" start="0.148" />
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="torso_com" valueReference="3" description="Bar to torso centre of mass (l_cu)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" start="0.073" />
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="leg_com" valueReference="4" description="Hip to leg centre of mass (l_ca)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0" start="0.083" />
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="torso_inertia" valueReference="5" description="Torso moment of inertia about its centre of mass (J_u)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0.0" start="0.00129" />
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="leg_inertia" valueReference="6" description="Leg moment of inertia about its centre of mass (J_a)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0.0" start="0.00075" />
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="gravity" valueReference="7" description="Gravitational acceleration (g)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s2" min="0.0" start="9.81" />
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="theta_torso_0" valueReference="8" description="Initial torso angle from the downward vertical" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0.0" />
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="theta_hip_0" valueReference="9" description="Initial hip angle, leg relative to the torso" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0.0" />
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="omega_torso_0" valueReference="10" description="Initial torso angular velocity" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0.0" />
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="omega_hip_0" valueReference="11" description="Initial hip angular velocity" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0.0" />
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="solver_step" valueReference="12" description="Largest RK4 sub-step of a communication step" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" start="0.00025" />
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="hip_torque" valueReference="13" description="Hip torque acting on the leg" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0" />
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="theta_torso" valueReference="14" description="Torso angle from the downward vertical (starts at theta_torso_0)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad" />
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="theta_hip" valueReference="15" description="Hip angle, leg relative to the torso (starts at theta_hip_0)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad" />
    </ScalarVariable>
    <!-- 17 --><ScalarVariable name="omega_torso" valueReference="16" description="Torso angular velocity (starts at omega_torso_0)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s" />
    </ScalarVariable>
    <!-- 18 --><ScalarVariable name="omega_hip" valueReference="17" description="Hip angular velocity (starts at omega_hip_0)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s" />
    </ScalarVariable>
    <!-- 19 --><ScalarVariable name="momentum_torso" valueReference="18" description="Conjugate momentum of the torso angle, first row of M(q) dq" causality="output" variability="continuous" initial="calculated">
      <Real unit="kg.m2/s" />
    </ScalarVariable>
    <!-- 20 --><ScalarVariable name="max_substeps" valueReference="0" description="A step needing more RK4 sub-steps is refused" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" start="1000000" />
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="15" dependencies="" />
      <Unknown index="16" dependencies="" />
      <Unknown index="17" dependencies="" />
      <Unknown index="18" dependencies="" />
      <Unknown index="19" dependencies="" />
    </Outputs>
    <InitialUnknowns>
      <Unknown index="15" dependencies="9" />
      <Unknown index="16" dependencies="10" />
      <Unknown index="17" dependencies="11" />
      <Unknown index="18" dependencies="12" />
      <Unknown index="19" dependencies="1 2 3 4 5 6 7 10 11 12" />
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
