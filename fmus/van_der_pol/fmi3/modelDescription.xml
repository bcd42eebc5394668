<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="van_der_pol_fmi3"
  description="Van der Pol oscillator (FMI 3.0 model exchange and co-simulation): a conformance FMU for solver accuracy"
  generationTool="hil"
  instantiationToken="{6a3f0c55-90d2-4b7e-8c1f-2d4e5a6b7c80}">

  <ModelExchange modelIdentifier="van_der_pol_fmi3" canGetAndSetFMUState="true" canSerializeFMUState="true"/>

  <CoSimulation modelIdentifier="van_der_pol_fmi3" canHandleVariableCommunicationStepSize="true"
                canGetAndSetFMUState="true" canSerializeFMUState="true"/>

  <LogCategories>
    <Category name="logEvents" description="Events"/>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="20" stepSize="1e-2"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="Simulation time"/>
    <Float64 name="x0" valueReference="1" causality="output" variability="continuous" initial="calculated" description="First state"/>
    <Float64 name="der(x0)" valueReference="2" causality="local" variability="continuous" initial="calculated" derivative="1"/>
    <Float64 name="x1" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Second state"/>
    <Float64 name="der(x1)" valueReference="4" causality="local" variability="continuous" initial="calculated" derivative="3"/>
    <Float64 name="mu" valueReference="5" causality="parameter" variability="fixed" start="1" description="Damping"/>
    <Float64 name="x0_start" valueReference="6" causality="parameter" variability="fixed" start="2" description="Initial x0"/>
    <Float64 name="x1_start" valueReference="7" causality="parameter" variability="fixed" start="0" description="Initial x1"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="1"/>
    <Output valueReference="3"/>
    <ContinuousStateDerivative valueReference="2"/>
    <ContinuousStateDerivative valueReference="4"/>
    <InitialUnknown valueReference="1"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
  </ModelStructure>

</fmiModelDescription>
