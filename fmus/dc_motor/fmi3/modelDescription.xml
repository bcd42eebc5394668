<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="dc_motor_fmi3"
  description="DC motor with a wheel (FMI 3.0 co-simulation): armature circuit and rotor, RK4 internal steps"
  generationTool="hil"
  generationDateAndTime="2026-12-13T00:00:00+00:00"
  instantiationToken="{8c4e810f-3df3-4a00-8276-176fa3c9f003}">

  <ModelExchange modelIdentifier="dc_motor_fmi3"/>

  <CoSimulation modelIdentifier="dc_motor_fmi3"/>

  <UnitDefinitions>
    <Unit name="A"/>
    <Unit name="H"/>
    <Unit name="A/s"/>
    <Unit name="N.m"/>
    <Unit name="N.m.s/rad"/>
    <Unit name="N.m/A"/>
    <Unit name="V"/>
    <Unit name="V.s/rad"/>
    <Unit name="kg.m2"/>
    <Unit name="ohm"/>
    <Unit name="rad"/>
    <Unit name="rad/s"/>
    <Unit name="rad/s2"/>
    <Unit name="s"/>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="Log error messages"/>
  </LogCategories>

  <DefaultExperiment
    startTime="0.0"
    stopTime="2.0"
    stepSize="1e-3"
  />

  <ModelVariables>
    <Float64 name="time" unit="s" valueReference="0" causality="independent" variability="continuous" description="Simulation time"/>
    <Float64 name="R" unit="ohm" valueReference="1" causality="parameter" variability="fixed" description="Armature resistance" start="2"/>
    <Float64 name="L" unit="H" valueReference="2" causality="parameter" variability="fixed" description="Armature inductance" start="0.001"/>
    <Float64 name="Kt" unit="N.m/A" valueReference="3" causality="parameter" variability="fixed" description="Torque constant" start="0.4"/>
    <Float64 name="Ke" unit="V.s/rad" valueReference="4" causality="parameter" variability="fixed" description="Back-EMF constant" start="0.4"/>
    <Float64 name="J" unit="kg.m2" valueReference="5" causality="parameter" variability="fixed" description="Rotor and wheel inertia" start="0.005"/>
    <Float64 name="b" unit="N.m.s/rad" valueReference="6" causality="parameter" variability="fixed" description="Viscous friction" start="0.001"/>
    <Float64 name="h_max" unit="s" valueReference="7" causality="parameter" variability="fixed" description="Largest internal integration step" start="0.0001"/>
    <Float64 name="V" unit="V" valueReference="8" causality="input" variability="continuous" description="Armature voltage" start="0"/>
    <Float64 name="tau_load" unit="N.m" valueReference="9" causality="input" variability="continuous" description="Load torque on the shaft" start="0"/>
    <Float64 name="omega" unit="rad/s" valueReference="10" causality="output" variability="continuous" description="Shaft speed" initial="exact" start="0"/>
    <Float64 name="theta" unit="rad" valueReference="11" causality="output" variability="continuous" description="Shaft angle, unwrapped" initial="exact" start="0"/>
    <Float64 name="i" unit="A" valueReference="12" causality="output" variability="continuous" description="Armature current" initial="exact" start="0"/>
    <Float64 name="der(i)" unit="A/s" valueReference="13" causality="local" variability="continuous" derivative="12" description="Rate of the armature current"/>
    <Float64 name="der(omega)" unit="rad/s2" valueReference="14" causality="local" variability="continuous" derivative="10" description="Shaft acceleration"/>
    <Float64 name="der(theta)" unit="rad/s" valueReference="15" causality="local" variability="continuous" derivative="11" description="Shaft speed (rate of the angle)"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="10"/>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <ContinuousStateDerivative valueReference="13"/>
    <ContinuousStateDerivative valueReference="14"/>
    <ContinuousStateDerivative valueReference="15"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="14"/>
    <InitialUnknown valueReference="15"/>
  </ModelStructure>

</fmiModelDescription>