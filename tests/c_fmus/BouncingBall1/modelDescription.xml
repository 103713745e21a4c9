<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="BouncingBall1" modelIdentifier="BouncingBall1"
  guid="{0c7e2f4a-9b1d-4e63-8a25-d3f6b1c0e947}"
  description="BouncingBall as FMI 1.0 Model Exchange: a state event, a time event (a kick) and a step event (apex) (hand-written test FMU)"
  generationTool="hand-written (acrobot-cosim tests/c_fmus)" variableNamingConvention="structured" numberOfContinuousStates="2"
  numberOfEventIndicators="1">
  <DefaultExperiment startTime="0.0" stopTime="3.0" />
  <ModelVariables>
    <ScalarVariable name="h" valueReference="0" description="height" causality="output"><Real start="1.0" fixed="true" /></ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="1" causality="internal"><Real /></ScalarVariable>
    <ScalarVariable name="v" valueReference="2" description="velocity, up" causality="output"><Real start="0.0" fixed="true" /></ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="3" causality="internal"><Real /></ScalarVariable>
    <ScalarVariable name="g" valueReference="4" description="gravity" variability="parameter" causality="internal"><Real start="9.81" /></ScalarVariable>
    <ScalarVariable name="e" valueReference="5" description="coefficient of restitution" variability="parameter" causality="internal"><Real start="0.8" /></ScalarVariable>
    <ScalarVariable name="v_min" valueReference="6" description="below this bounce speed the ball rests" variability="parameter" causality="internal"><Real start="0.05" /></ScalarVariable>
    <ScalarVariable name="t_kick" valueReference="7" description="time of the kick (a time event)" variability="parameter" causality="internal"><Real start="1.7" /></ScalarVariable>
    <ScalarVariable name="dv" valueReference="8" description="velocity added by the kick" variability="parameter" causality="internal"><Real start="3.0" /></ScalarVariable>
    <ScalarVariable name="bounces" valueReference="0" description="bounces so far" variability="discrete" causality="output"><Integer start="0" /></ScalarVariable>
    <ScalarVariable name="apexes" valueReference="1" description="apexes passed so far (step events)" variability="discrete" causality="output"><Integer start="0" /></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>
