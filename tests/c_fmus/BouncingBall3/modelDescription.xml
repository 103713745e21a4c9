<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="BouncingBall3" instantiationToken="{b3a1d6e2-5c4f-4d8a-9e17-2f6c0b8a7d35}"
  description="BouncingBall as FMI 3.0 Model Exchange: a state event, a time event (a kick) and a step event (apex) (hand-written test FMU)"
  generationTool="hand-written (acrobot-cosim tests/c_fmus)" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="BouncingBall3" needsCompletedIntegratorStep="true" />
  <LogCategories>
    <Category name="logStatusError" description="Errors, always logged" />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="3.0" />
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" />
    <Float64 name="h" valueReference="1" description="height" causality="output" variability="continuous" initial="exact" start="1.0" />
    <Float64 name="der(h)" valueReference="2" causality="local" variability="continuous" derivative="1" />
    <Float64 name="v" valueReference="3" description="velocity, up" causality="output" variability="continuous" initial="exact" start="0.0" />
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" derivative="3" />
    <Float64 name="g" valueReference="5" description="gravity" causality="parameter" variability="fixed" start="9.81" />
    <Float64 name="e" valueReference="6" description="coefficient of restitution" causality="parameter" variability="fixed" start="0.8" min="0" max="1" />
    <Float64 name="v_min" valueReference="7" description="below this bounce speed the ball rests" causality="parameter" variability="fixed" start="0.05" />
    <Float64 name="t_kick" valueReference="8" description="time of the kick (a time event)" causality="parameter" variability="fixed" start="1.7" />
    <Float64 name="dv" valueReference="9" description="velocity added by the kick" causality="parameter" variability="fixed" start="3.0" />
    <Int32 name="bounces" valueReference="10" description="bounces so far (counted in a second event iteration)" causality="output" variability="discrete" initial="exact" start="0" />
    <Int32 name="apexes" valueReference="11" description="apexes passed so far (step events)" causality="output" variability="discrete" initial="exact" start="0" />
    <Float64 name="z" valueReference="12" description="the event indicator (h, or 1 at rest)" causality="local" variability="continuous" />
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="" />
    <Output valueReference="3" dependencies="" />
    <Output valueReference="10" dependencies="" />
    <Output valueReference="11" dependencies="" />
    <ContinuousStateDerivative valueReference="2" />
    <ContinuousStateDerivative valueReference="4" />
    <InitialUnknown valueReference="2" />
    <InitialUnknown valueReference="4" />
    <EventIndicator valueReference="12" />
  </ModelStructure>
</fmiModelDescription>
