<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="HILBench" guid="{hil-bench-interface-1}" description="SUGAR bench over the HIL serial link (hil.bridge:BenchComponent); interface only" generationTool="python -m hil.bridge interface" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="HILBench" canHandleVariableCommunicationStepSize="false"/>
  <UnitDefinitions>
    <Unit name="kg"/>
    <Unit name="kg.m2"/>
    <Unit name="m"/>
    <Unit name="m/s2"/>
    <Unit name="rad"/>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="q_a_ref" valueReference="1" causality="input" variability="continuous" description="servo setpoint (sent as the nearest goal count, clamped to the limits)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <ScalarVariable name="q_u" valueReference="2" causality="output" variability="continuous" description="bar angle from the encoder (0 = hanging down)">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="q_a" valueReference="3" causality="output" variability="continuous" description="hip angle from the servo's Present Position (0 = legs straight)">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="q_a_goal" valueReference="4" causality="output" variability="continuous" description="the goal the servo holds now (as the device reports it)">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="encoder" valueReference="5" causality="output" variability="discrete" description="encoder count from the device's zero">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="servo_position" valueReference="6" causality="output" variability="discrete" description="servo Present Position [counts]">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="goal_position" valueReference="7" causality="output" variability="discrete" description="servo goal [counts]">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="status" valueReference="8" causality="output" variability="discrete" description="device status bits (hil.protocol.Status)">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="device_tick" valueReference="9" causality="output" variability="discrete" description="the device's tick number of this telemetry">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="command_age_us" valueReference="10" causality="output" variability="discrete" description="device-reported age of the last setpoint it applied [us]">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="misses" valueReference="11" causality="output" variability="discrete" description="consecutive missed ticks (lost telemetry or late command) up to now">
      <Integer/>
    </ScalarVariable>
    <ScalarVariable name="gap" valueReference="12" causality="output" variability="discrete" description="telemetry of this tick was lost: every output holds its last value">
      <Boolean/>
    </ScalarVariable>
    <ScalarVariable name="late" valueReference="13" causality="output" variability="discrete" description="the previous tick's command missed its deadline and was not sent (the device held its goal)">
      <Boolean/>
    </ScalarVariable>
    <ScalarVariable name="armed" valueReference="14" causality="output" variability="discrete" description="the device follows setpoints">
      <Boolean/>
    </ScalarVariable>
    <ScalarVariable name="watchdog" valueReference="15" causality="output" variability="discrete" description="the device's watchdog tripped">
      <Boolean/>
    </ScalarVariable>
    <ScalarVariable name="m_u" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="kg" start="0.2112"/>
    </ScalarVariable>
    <ScalarVariable name="m_a" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="kg" start="0.1979"/>
    </ScalarVariable>
    <ScalarVariable name="l_u" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="m" start="0.148"/>
    </ScalarVariable>
    <ScalarVariable name="l_a" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="m" start="0.145"/>
    </ScalarVariable>
    <ScalarVariable name="l_cu" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="m" start="0.073"/>
    </ScalarVariable>
    <ScalarVariable name="l_ca" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="m" start="0.083"/>
    </ScalarVariable>
    <ScalarVariable name="J_u" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="kg.m2" start="0.00129"/>
    </ScalarVariable>
    <ScalarVariable name="J_a" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="kg.m2" start="0.00075"/>
    </ScalarVariable>
    <ScalarVariable name="g" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="acrobot model parameter (for the controller and the analysis; the bench does not use it)">
      <Real unit="m/s2" start="9.81"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
