<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="TypedIO1" modelIdentifier="TypedIO1"
  guid="{6b0d5a8e-1f3c-4d2a-9e7b-5c4a3b2d1e0f}"
  description="Every FMI 1.0 type, outputs in closed form, a gain read from resources/gain.txt (hand-written test FMU)"
  generationTool="hand-written (acrobot-cosim tests/c_fmus)" variableNamingConvention="flat" numberOfContinuousStates="0"
  numberOfEventIndicators="0">
  <DefaultExperiment startTime="0.0" stopTime="1.0" />
  <ModelVariables>
    <ScalarVariable name="k" valueReference="0" variability="parameter" causality="internal"><Real start="1.0" /></ScalarVariable>
    <ScalarVariable name="threshold" valueReference="1" variability="parameter" causality="internal"><Real start="1.5" /></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input"><Real start="0.0" /></ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output"><Real /></ScalarVariable>
    <ScalarVariable name="gain" valueReference="4" variability="constant" causality="output" description="read from resources/gain.txt"><Real /></ScalarVariable>
    <ScalarVariable name="offset" valueReference="0" variability="parameter" causality="internal"><Integer start="0" /></ScalarVariable>
    <ScalarVariable name="count" valueReference="1" variability="discrete" causality="output"><Integer /></ScalarVariable>
    <ScalarVariable name="label_len" valueReference="2" variability="discrete" causality="output"><Integer /></ScalarVariable>
    <ScalarVariable name="invert" valueReference="0" variability="discrete" causality="input"><Boolean start="false" /></ScalarVariable>
    <ScalarVariable name="above" valueReference="1" variability="discrete" causality="output"><Boolean /></ScalarVariable>
    <ScalarVariable name="label" valueReference="0" variability="parameter" causality="internal"><String start="abc" /></ScalarVariable>
  </ModelVariables>
  <Implementation>
    <CoSimulation_StandAlone>
      <Capabilities canHandleVariableCommunicationStepSize="true" canHandleEvents="true" canRejectSteps="false"
        canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canSignalEvents="false"
        canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" />
    </CoSimulation_StandAlone>
  </Implementation>
</fmiModelDescription>
