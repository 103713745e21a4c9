<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="BouncingBall" guid="{6f3c9d0a-2b7e-4c1f-9a55-0e8d7b1c4a21}"
  description="A bouncing ball with a state event, a time event (a kick), a step event (apex) and input events, Model Exchange only (hand-written test FMU)"
  generationTool="hand-written (acrobot-cosim tests/c_fmus)" variableNamingConvention="structured" numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="BouncingBall" completedIntegratorStepNotNeeded="false" canGetAndSetFMUstate="false"
    canSerializeFMUstate="false" providesDirectionalDerivative="false" />
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1" /></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1" /></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2" /></Unit>
    <Unit name="s"><BaseUnit s="1" /></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors, always logged" />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="3.0" />
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="h" valueReference="0" description="height" causality="output" variability="continuous" initial="exact">
      <Real start="1.0" unit="m" />
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="der(h)" valueReference="1" causality="local" variability="continuous" initial="calculated">
      <Real derivative="1" unit="m/s" />
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="v" valueReference="2" description="velocity, up" causality="output" variability="continuous" initial="exact">
      <Real start="0.0" unit="m/s" />
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="der(v)" valueReference="3" causality="local" variability="continuous" initial="calculated">
      <Real derivative="3" unit="m/s2" />
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="g" valueReference="4" description="gravity" causality="parameter" variability="fixed" initial="exact">
      <Real start="9.81" unit="m/s2" />
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="e" valueReference="5" description="coefficient of restitution" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.8" min="0" max="1" />
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="v_min" valueReference="6" description="below this bounce speed the ball rests" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.05" unit="m/s" />
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="t_kick" valueReference="7" description="time of the kick (a time event)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.7" unit="s" />
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="dv" valueReference="8" description="velocity added by the kick" causality="parameter" variability="fixed" initial="exact">
      <Real start="3.0" unit="m/s" />
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="kick_dv" valueReference="9" description="velocity added per unit the input kicks rises" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.0" unit="m/s" />
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="t_terminate" valueReference="10" description="the FMU asks to end the simulation then (a time event)" causality="parameter" variability="fixed" initial="exact">
      <Real start="1e9" unit="s" />
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="bounces" valueReference="0" description="bounces so far (counted in a second event iteration)" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="apexes" valueReference="1" description="apexes passed so far (step events)" causality="output" variability="discrete" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="kicks" valueReference="2" description="each unit it rises kicks the ball up by kick_dv (an input event)" causality="input" variability="discrete">
      <Integer start="0" />
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies="" />
      <Unknown index="3" dependencies="" />
      <Unknown index="12" dependencies="" />
      <Unknown index="13" dependencies="" />
    </Outputs>
    <Derivatives>
      <Unknown index="2" />
      <Unknown index="4" />
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="2" />
      <Unknown index="4" />
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
