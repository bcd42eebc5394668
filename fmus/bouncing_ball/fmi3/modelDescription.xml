<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="bouncing_ball_fmi3"
  description="Bouncing ball with discrete inputs (FMI 3.0 model exchange and co-simulation): a conformance FMU"
  generationTool="hil"
  instantiationToken="{b0c1a7e2-3f55-4d1e-9a0b-5c2f6e8d9a11}">

  <ModelExchange modelIdentifier="bouncing_ball_fmi3" canGetAndSetFMUState="true" canSerializeFMUState="true"/>

  <CoSimulation modelIdentifier="bouncing_ball_fmi3" canHandleVariableCommunicationStepSize="true"
                canGetAndSetFMUState="true" canSerializeFMUState="true"/>

  <UnitDefinitions>
    <Unit name="m"/>
    <Unit name="m/s"/>
    <Unit name="m/s2"/>
    <Unit name="s"/>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Events and termination requests"/>
    <Category name="logStatusError" description="Errors"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="3" stepSize="1e-3"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s" description="Simulation time"/>
    <Float64 name="h" valueReference="1" causality="output" variability="continuous" initial="calculated" unit="m" description="Height of the ball"/>
    <Float64 name="der(h)" valueReference="2" causality="local" variability="continuous" initial="calculated" derivative="1" unit="m/s" description="Rate of the height"/>
    <Float64 name="v" valueReference="3" causality="output" variability="continuous" initial="calculated" unit="m/s" description="Vertical speed (up)"/>
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" initial="calculated" derivative="3" unit="m/s2" description="Acceleration"/>
    <Float64 name="g" valueReference="5" causality="parameter" variability="fixed" start="9.81" unit="m/s2" description="Gravity"/>
    <Float64 name="e" valueReference="6" causality="input" variability="discrete" start="0.7" description="Coefficient of restitution"/>
    <Float64 name="h0" valueReference="7" causality="parameter" variability="fixed" start="1" unit="m" description="Initial height"/>
    <Float64 name="push" valueReference="8" causality="input" variability="continuous" start="0" unit="m/s2" description="Extra vertical acceleration"/>
    <Int32 name="max_bounces" valueReference="9" causality="input" variability="discrete" start="1000" description="Terminate the simulation after this many bounces"/>
    <Boolean name="sticky" valueReference="10" causality="input" variability="discrete" start="false" description="When true the next bounce stops the ball"/>
    <String name="label" valueReference="11" causality="input" variability="discrete" description="A name (its length is label_length)">
      <Start value="ball"/>
    </String>
    <Int32 name="bounces" valueReference="12" causality="output" variability="discrete" initial="calculated" description="Bounces so far"/>
    <Int32 name="label_length" valueReference="13" causality="output" variability="discrete" initial="calculated" description="Length of label"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="1"/>
    <Output valueReference="3"/>
    <Output valueReference="12"/>
    <Output valueReference="13" dependencies="11"/>
    <ContinuousStateDerivative valueReference="2"/>
    <ContinuousStateDerivative valueReference="4"/>
    <InitialUnknown valueReference="1"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="12"/>
    <InitialUnknown valueReference="13" dependencies="11"/>
    <EventIndicator valueReference="1"/>
  </ModelStructure>

</fmiModelDescription>
