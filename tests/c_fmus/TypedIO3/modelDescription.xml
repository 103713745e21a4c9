<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="TypedIO3" instantiationToken="{3f1c2b9e-7a41-4e0d-9c55-0e4b7f1d2a63}"
  description="Every FMI 3.0 type, arrays sized by a structural parameter, Binary and String, a time and a state event (hand-written test FMU)"
  generationTool="hand-written (acrobot-cosim tests/c_fmus)" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="TypedIO3" canHandleVariableCommunicationStepSize="true" hasEventMode="true"
    canReturnEarlyAfterIntermediateUpdate="false" providesIntermediateUpdate="false" />
  <TypeDefinitions>
    <EnumerationType name="Speed">
      <Item name="slow" value="1" />
      <Item name="fast" value="2" />
    </EnumerationType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors, always logged" />
    <Category name="logEvents" description="Events" />
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="1.0" stepSize="0.01" />
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" />
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="3" description="length of v and w, columns of M" />
    <Float64 name="gain" valueReference="2" causality="parameter" variability="fixed" start="2.0" />
    <Float32 name="k32" valueReference="3" causality="parameter" variability="fixed" start="0.1" />
    <Int8 name="i8" valueReference="4" causality="parameter" variability="fixed" start="-3" />
    <UInt8 name="u8" valueReference="5" causality="parameter" variability="fixed" start="200" />
    <Int16 name="i16" valueReference="6" causality="parameter" variability="fixed" start="-30000" />
    <UInt16 name="u16" valueReference="7" causality="parameter" variability="fixed" start="60000" />
    <Int32 name="i32" valueReference="8" causality="parameter" variability="fixed" start="-2000000000" />
    <UInt32 name="u32" valueReference="9" causality="parameter" variability="fixed" start="4000000000" />
    <Int64 name="i64" valueReference="10" causality="parameter" variability="fixed" start="-9000000000000" />
    <UInt64 name="u64" valueReference="11" causality="parameter" variability="fixed" start="10000000000000" />
    <Boolean name="flag" valueReference="12" causality="parameter" variability="fixed" start="false" />
    <Enumeration name="mode" valueReference="13" declaredType="Speed" causality="parameter" variability="fixed" start="1" />
    <String name="label" valueReference="14" causality="parameter" variability="fixed">
      <Start value="hello" />
    </String>
    <Binary name="blob" valueReference="15" causality="parameter" variability="fixed">
      <Start value="0a0b0c" />
    </Binary>
    <Float64 name="u" valueReference="16" causality="input" variability="continuous" start="0" />
    <Float64 name="v" valueReference="17" causality="input" variability="continuous" start="0 0 0">
      <Dimension valueReference="1" />
    </Float64>
    <Float64 name="period" valueReference="18" causality="parameter" variability="fixed" start="0.25" description="of the time events" />
    <Float64 name="scale" valueReference="19" causality="calculatedParameter" variability="fixed" initial="calculated" description="read from resources/scale.txt" />
    <Float64 name="y64" valueReference="20" causality="output" variability="continuous" />
    <Float32 name="y32" valueReference="21" causality="output" variability="continuous" />
    <Int8 name="o_i8" valueReference="22" causality="output" variability="discrete" />
    <UInt8 name="o_u8" valueReference="23" causality="output" variability="discrete" />
    <Int16 name="o_i16" valueReference="24" causality="output" variability="discrete" />
    <UInt16 name="o_u16" valueReference="25" causality="output" variability="discrete" />
    <Int32 name="o_i32" valueReference="26" causality="output" variability="discrete" />
    <UInt32 name="o_u32" valueReference="27" causality="output" variability="discrete" />
    <Int64 name="o_i64" valueReference="28" causality="output" variability="discrete" />
    <UInt64 name="o_u64" valueReference="29" causality="output" variability="discrete" />
    <Boolean name="o_bool" valueReference="30" causality="output" variability="discrete" />
    <Enumeration name="o_mode" valueReference="31" declaredType="Speed" causality="output" variability="discrete" />
    <Float64 name="w" valueReference="32" causality="output" variability="continuous">
      <Dimension valueReference="1" />
    </Float64>
    <Float64 name="M" valueReference="33" causality="output" variability="continuous">
      <Dimension start="2" />
      <Dimension valueReference="1" />
    </Float64>
    <Int32 name="label_len" valueReference="34" causality="output" variability="discrete" />
    <UInt32 name="blob_sum" valueReference="35" causality="output" variability="discrete" />
    <Int32 name="crossings" valueReference="36" causality="output" variability="discrete" />
    <Int32 name="ticks" valueReference="37" causality="output" variability="discrete" />
    <Int32 name="i_in" valueReference="38" causality="input" variability="discrete" start="0" />
    <Boolean name="b_in" valueReference="39" causality="input" variability="discrete" start="false" />
    <Float64 name="fail_at" valueReference="40" causality="parameter" variability="fixed" start="-1" description="the step past it fails (negative: never)" />
    <Float64 name="stop_at" valueReference="41" causality="parameter" variability="fixed" start="-1" description="the step past it asks to terminate (negative: never)" />
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="20" />
    <Output valueReference="21" />
    <Output valueReference="22" />
    <Output valueReference="23" />
    <Output valueReference="24" />
    <Output valueReference="25" />
    <Output valueReference="26" />
    <Output valueReference="27" />
    <Output valueReference="28" />
    <Output valueReference="29" />
    <Output valueReference="30" />
    <Output valueReference="31" />
    <Output valueReference="32" />
    <Output valueReference="33" />
    <Output valueReference="34" />
    <Output valueReference="35" />
    <Output valueReference="36" />
    <Output valueReference="37" />
    <InitialUnknown valueReference="19" />
    <InitialUnknown valueReference="20" />
    <InitialUnknown valueReference="21" />
    <InitialUnknown valueReference="22" />
    <InitialUnknown valueReference="23" />
    <InitialUnknown valueReference="24" />
    <InitialUnknown valueReference="25" />
    <InitialUnknown valueReference="26" />
    <InitialUnknown valueReference="27" />
    <InitialUnknown valueReference="28" />
    <InitialUnknown valueReference="29" />
    <InitialUnknown valueReference="30" />
    <InitialUnknown valueReference="31" />
    <InitialUnknown valueReference="32" />
    <InitialUnknown valueReference="33" />
    <InitialUnknown valueReference="34" />
    <InitialUnknown valueReference="35" />
    <InitialUnknown valueReference="36" />
    <InitialUnknown valueReference="37" />
  </ModelStructure>
</fmiModelDescription>
