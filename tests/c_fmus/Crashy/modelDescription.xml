<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Crashy" guid="{5bd72e7a-c9ee-4f06-b7d9-c79b3259f802}"
  description="Faults on purpose above a threshold: abort, SIGSEGV, hang or fmi2Error (hand-written test FMU)"
  generationTool="hand-written (acrobot-cosim tests/c_fmus)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Crashy" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"
    maxOutputDerivativeOrder="0" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false" />
  <UnitDefinitions>
    <Unit name="s">
      <BaseUnit s="1" />
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors, always logged" />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.01" />
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="x" valueReference="0" description="y = x time; faults when x > threshold" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.0" />
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="threshold" valueReference="1" description="x above it faults" causality="parameter" variability="fixed" initial="exact">
      <Real start="1.0" />
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="t_fault" valueReference="2" description="the fault happens in the first step starting at t >= t_fault" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5" unit="s" />
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="y" valueReference="3" description="x time" causality="output" variability="continuous" initial="calculated">
      <Real />
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="mode" valueReference="0" description="0 abort, 1 SIGSEGV, 2 hang, 3 fmi2Error" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" min="0" max="3" />
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4" dependencies="" />
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4" />
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
