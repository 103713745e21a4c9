<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="TypedIO" guid="{d8bb9467-4393-4bb4-9788-16cf3c701c9d}"
  description="Every FMI 2.0 type and causality, outputs in closed form, a gain read from resources/gain.txt (hand-written test FMU)"
  generationTool="hand-written (acrobot-cosim tests/c_fmus)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="TypedIO" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false" />
  <LogCategories>
    <Category name="logStatusError" description="Errors, always logged" />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.1" />
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="k" valueReference="0" description="slope of f(t)" causality="parameter" variability="tunable" initial="exact">
      <Real start="1.0" />
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="threshold" valueReference="1" description="above = y > threshold" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.0" />
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="gain" valueReference="2" description="read from resources/gain.txt at instantiate" causality="calculatedParameter" variability="fixed" initial="calculated">
      <Real />
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="u" valueReference="3" description="added to gain f(t)" causality="input" variability="continuous">
      <Real start="0.0" />
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="y" valueReference="4" description="s (gain f(t) + u), s = -1 if invert" causality="output" variability="continuous" initial="calculated">
      <Real />
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="offset" valueReference="0" description="counter at t = 0" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" />
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="increment" valueReference="1" description="added to counter at each step (value held over the step)" causality="input" variability="discrete">
      <Integer start="1" />
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="counter" valueReference="2" description="offset + the increments of the steps so far (if enabled)" causality="output" variability="discrete" initial="calculated">
      <Integer />
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="enabled" valueReference="0" description="counter counts" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true" />
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="invert" valueReference="1" description="negates y" causality="input" variability="discrete">
      <Boolean start="false" />
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="above" valueReference="2" description="y > threshold" causality="output" variability="discrete" initial="calculated">
      <Boolean />
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="mode" valueReference="0" description="f(t) = k t (linear) or k t^2 (quadratic)" causality="parameter" variability="fixed" initial="exact">
      <String start="linear" />
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="4 10" />
      <Unknown index="8" dependencies="" />
      <Unknown index="11" dependencies="4 10" />
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" />
      <Unknown index="5" />
      <Unknown index="8" />
      <Unknown index="11" />
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
