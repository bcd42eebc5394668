<?xml version="1.0" encoding="UTF-8"?>
<!-- clocks_fmi3: every FMI 3.0 clock kind, for hil's importer tests (co-simulation with event mode, and
     scheduled execution). Written for hil; strict about what an importer must do (see sources/clocks_fmi3.c).

     tick       input clock, periodic (intervalVariability constant, 10 ms)   ticks += 1
     trigger    input clock, triggered (the importer ticks it)                triggers += 1, held = 2 sample_in,
                                                                               and countdown is scheduled at now + delay
     countdown  input clock, countdown (the FMU sets its interval)            countdowns += 1
     alarm      output clock, ticks at an input clock's tick when (ticks + triggers + countdowns) % alarm_every == 0
     crossing   output clock, ticks in step mode when x = integral of u crosses a multiple of level (co-simulation)
-->
<fmiModelDescription fmiVersion="3.0" modelName="clocks" description="FMI 3.0 clocks: periodic, triggered, countdown, output"
    generationTool="hil (fmus/clocks)" instantiationToken="{5b2f7c1e-6f0a-4f7e-9a51-3c0de1c10c55}">
  <CoSimulation modelIdentifier="clocks_fmi3" canHandleVariableCommunicationStepSize="true" hasEventMode="true"
      canReturnEarlyAfterIntermediateUpdate="true" providesIntermediateUpdate="true"/>
  <ScheduledExecution modelIdentifier="clocks_fmi3"/>
  <LogCategories>
    <Category name="logEvents" description="clock ticks and events"/>
    <Category name="logStatusError" description="errors: a clock or a clocked variable used out of turn"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.1" stepSize="1e-3"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" description="time"/>
    <Float64 name="u" valueReference="1" causality="input" variability="continuous" start="0" description="rate of x"/>
    <Float64 name="x" valueReference="2" causality="output" variability="continuous" initial="exact" start="0" description="integral of u"/>
    <Float64 name="level" valueReference="3" causality="parameter" variability="fixed" start="1" description="crossing ticks at each multiple of it"/>
    <Float64 name="delay" valueReference="4" causality="parameter" variability="fixed" start="0.025" description="countdown interval after a trigger tick (s)"/>
    <Int32 name="alarm_every" valueReference="5" causality="parameter" variability="fixed" start="5" description="alarm ticks every that many input ticks"/>
    <Float64 name="sample_in" valueReference="6" causality="input" variability="discrete" start="0" clocks="1002" description="sampled at trigger ticks"/>
    <Float64 name="held" valueReference="7" causality="output" variability="discrete" initial="exact" start="0" clocks="1002" description="2 sample_in at the last trigger tick"/>
    <Int32 name="ticks" valueReference="8" causality="output" variability="discrete" initial="exact" start="0" clocks="1001" description="ticks of tick"/>
    <Int32 name="triggers" valueReference="9" causality="output" variability="discrete" initial="exact" start="0" clocks="1002" description="ticks of trigger"/>
    <Int32 name="countdowns" valueReference="10" causality="output" variability="discrete" initial="exact" start="0" clocks="1003" description="ticks of countdown"/>
    <Int32 name="alarms" valueReference="11" causality="output" variability="discrete" initial="exact" start="0" clocks="1004" description="ticks of alarm"/>
    <Int32 name="crossings" valueReference="12" causality="output" variability="discrete" initial="exact" start="0" clocks="1005" description="ticks of crossing"/>
    <Clock name="tick" valueReference="1001" causality="input" intervalVariability="constant" intervalDecimal="0.01" priority="0" description="periodic input clock"/>
    <Clock name="trigger" valueReference="1002" causality="input" intervalVariability="triggered" priority="1" description="triggered input clock"/>
    <Clock name="countdown" valueReference="1003" causality="input" intervalVariability="countdown" priority="2" clocks="1002" description="countdown input clock"/>
    <Clock name="alarm" valueReference="1004" causality="output" intervalVariability="triggered" clocks="1001 1002 1003" description="output clock"/>
    <Clock name="crossing" valueReference="1005" causality="output" intervalVariability="triggered" description="output clock of a state event"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="2"/>
    <Output valueReference="7" dependencies="6"/>
    <Output valueReference="8"/>
    <Output valueReference="9"/>
    <Output valueReference="10"/>
    <Output valueReference="11"/>
    <Output valueReference="12"/>
    <Output valueReference="1004"/>
    <Output valueReference="1005"/>
    <InitialUnknown valueReference="1005"/>
  </ModelStructure>
</fmiModelDescription>
