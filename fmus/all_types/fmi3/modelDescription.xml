<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="all_types_fmi3"
  description="A variable of every FMI 3.0 type, arrays, time events and a termination request (model exchange and co-simulation): a conformance FMU"
  generationTool="hil"
  instantiationToken="{3d9b7e10-4c2a-4f6b-b8e1-7a5c9d0e2f34}">

  <ModelExchange modelIdentifier="all_types_fmi3" canGetAndSetFMUState="true" canSerializeFMUState="true"/>

  <CoSimulation modelIdentifier="all_types_fmi3" canHandleVariableCommunicationStepSize="true"
                canGetAndSetFMUState="true" canSerializeFMUState="true"/>

  <UnitDefinitions>
    <Unit name="s"/>
  </UnitDefinitions>

  <TypeDefinitions>
    <EnumerationType name="Color">
      <Item name="red" value="1"/>
      <Item name="green" value="2"/>
      <Item name="blue" value="3"/>
    </EnumerationType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Events and termination requests"/>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1" stepSize="1e-2"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time"/>
    <Float32 name="Float32_in" valueReference="1" causality="input" variability="continuous" start="1.5" description="Float32 input"/>
    <Float32 name="Float32_out" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Float32_in, fed through"/>
    <Float64 name="Float64_in" valueReference="3" causality="input" variability="continuous" start="2.5" description="Float64 input"/>
    <Float64 name="Float64_out" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Float64_in, fed through"/>
    <Int8 name="Int8_in" valueReference="5" causality="input" variability="discrete" start="-8" description="Int8 input"/>
    <Int8 name="Int8_out" valueReference="6" causality="output" variability="discrete" initial="calculated" description="Int8_in, fed through"/>
    <UInt8 name="UInt8_in" valueReference="7" causality="input" variability="discrete" start="200" description="UInt8 input"/>
    <UInt8 name="UInt8_out" valueReference="8" causality="output" variability="discrete" initial="calculated" description="UInt8_in, fed through"/>
    <Int16 name="Int16_in" valueReference="9" causality="input" variability="discrete" start="-16000" description="Int16 input"/>
    <Int16 name="Int16_out" valueReference="10" causality="output" variability="discrete" initial="calculated" description="Int16_in, fed through"/>
    <UInt16 name="UInt16_in" valueReference="11" causality="input" variability="discrete" start="60000" description="UInt16 input"/>
    <UInt16 name="UInt16_out" valueReference="12" causality="output" variability="discrete" initial="calculated" description="UInt16_in, fed through"/>
    <Int32 name="Int32_in" valueReference="13" causality="input" variability="discrete" start="-2000000000" description="Int32 input"/>
    <Int32 name="Int32_out" valueReference="14" causality="output" variability="discrete" initial="calculated" description="Int32_in, fed through"/>
    <UInt32 name="UInt32_in" valueReference="15" causality="input" variability="discrete" start="4000000000" description="UInt32 input"/>
    <UInt32 name="UInt32_out" valueReference="16" causality="output" variability="discrete" initial="calculated" description="UInt32_in, fed through"/>
    <Int64 name="Int64_in" valueReference="17" causality="input" variability="discrete" start="9223372036854775807" description="Int64 input"/>
    <Int64 name="Int64_out" valueReference="18" causality="output" variability="discrete" initial="calculated" description="Int64_in, fed through"/>
    <UInt64 name="UInt64_in" valueReference="19" causality="input" variability="discrete" start="18446744073709551615" description="UInt64 input"/>
    <UInt64 name="UInt64_out" valueReference="20" causality="output" variability="discrete" initial="calculated" description="UInt64_in, fed through"/>
    <Boolean name="Boolean_in" valueReference="21" causality="input" variability="discrete" start="true" description="Boolean input"/>
    <Boolean name="Boolean_out" valueReference="22" causality="output" variability="discrete" initial="calculated" description="Boolean_in, fed through"/>
    <String name="String_in" valueReference="23" causality="input" variability="discrete" description="String input">
      <Start value="hello"/>
    </String>
    <String name="String_out" valueReference="24" causality="output" variability="discrete" initial="calculated" description="String_in, fed through"/>
    <Binary name="Binary_in" valueReference="25" causality="input" variability="discrete" description="Binary input">
      <Start value="ff00"/>
    </Binary>
    <Binary name="Binary_out" valueReference="26" causality="output" variability="discrete" initial="calculated" description="Binary_in, fed through"/>
    <Enumeration name="Enumeration_in" valueReference="27" causality="input" variability="discrete" declaredType="Color" start="2" description="Enumeration input"/>
    <Enumeration name="Enumeration_out" valueReference="28" causality="output" variability="discrete" declaredType="Color" initial="calculated" description="Enumeration_in, fed through"/>
    <Float64 name="vec_in" valueReference="29" causality="input" variability="continuous" start="1 2 3" description="A vector input">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="gains" valueReference="30" causality="parameter" variability="fixed" start="1 10 100" description="Array parameter: vec_out = gains * vec_in">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="vec_out" valueReference="31" causality="output" variability="continuous" initial="calculated" description="gains * vec_in, element by element">
      <Dimension start="3"/>
    </Float64>
    <Int16 name="offsets" valueReference="32" causality="parameter" variability="tunable" start="100 -100" description="Array parameter (tunable): shifted = offsets + Int16_in">
      <Dimension start="2"/>
    </Int16>
    <Int16 name="shifted" valueReference="33" causality="output" variability="discrete" initial="calculated" description="offsets + Int16_in">
      <Dimension start="2"/>
    </Int16>
    <Float64 name="integral" valueReference="34" causality="output" variability="continuous" initial="calculated" description="Integral of Float64_in (a continuous state)"/>
    <Float64 name="der(integral)" valueReference="35" causality="local" variability="continuous" initial="calculated" derivative="34" description="Float64_in"/>
    <Float64 name="stop_at" valueReference="36" causality="parameter" variability="fixed" start="1000" unit="s" description="The FMU requests termination at this time (a time event)"/>
    <UInt16 name="ticks" valueReference="37" causality="output" variability="discrete" initial="calculated" description="Time events so far (one every 0.25 s)"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="2"/>
    <Output valueReference="4"/>
    <Output valueReference="6"/>
    <Output valueReference="8"/>
    <Output valueReference="10"/>
    <Output valueReference="12"/>
    <Output valueReference="14"/>
    <Output valueReference="16"/>
    <Output valueReference="18"/>
    <Output valueReference="20"/>
    <Output valueReference="22"/>
    <Output valueReference="24"/>
    <Output valueReference="26"/>
    <Output valueReference="28"/>
    <Output valueReference="31"/>
    <Output valueReference="33"/>
    <Output valueReference="34"/>
    <Output valueReference="37"/>
    <ContinuousStateDerivative valueReference="35"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="8"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="14"/>
    <InitialUnknown valueReference="16"/>
    <InitialUnknown valueReference="18"/>
    <InitialUnknown valueReference="20"/>
    <InitialUnknown valueReference="22"/>
    <InitialUnknown valueReference="24"/>
    <InitialUnknown valueReference="26"/>
    <InitialUnknown valueReference="28"/>
    <InitialUnknown valueReference="31"/>
    <InitialUnknown valueReference="33"/>
    <InitialUnknown valueReference="34"/>
    <InitialUnknown valueReference="37"/>
    <InitialUnknown valueReference="35"/>
  </ModelStructure>

</fmiModelDescription>
