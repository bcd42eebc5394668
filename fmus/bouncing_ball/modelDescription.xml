<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="bouncing_ball" guid="{c7e2b1a0-5d4f-4a3e-9b8c-1f2e3d4c5b6a}"
  description="Bouncing ball with Integer, Boolean, String and discrete Real inputs (FMI 2.0 model exchange): a conformance FMU"
  generationTool="hil (hand-written C)" variableNamingConvention="structured" numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="bouncing_ball" canGetAndSetFMUstate="true" canSerializeFMUstate="true"
    canNotUseMemoryManagementFunctions="true">
    <SourceFiles>
      <File name="bouncing_ball.c"/>
    </SourceFiles>
  </ModelExchange>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="h" valueReference="0" causality="output" variability="continuous" initial="exact" description="height">
      <Real unit="m" start="1"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="der(h)" valueReference="1" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s" derivative="1"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="v" valueReference="2" causality="output" variability="continuous" initial="exact" description="vertical speed (up)">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="der(v)" valueReference="3" causality="local" variability="continuous" initial="calculated">
      <Real unit="m/s2" derivative="3"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="g" valueReference="4" causality="parameter" variability="fixed" description="gravity">
      <Real unit="m/s2" start="9.81"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="e" valueReference="5" causality="input" variability="discrete" description="coefficient of restitution">
      <Real start="0.7"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="push" valueReference="6" causality="input" variability="continuous" description="extra vertical acceleration">
      <Real unit="m/s2" start="0"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="max_bounces" valueReference="0" causality="input" variability="discrete" description="terminate after this many bounces">
      <Integer start="1000"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="bounces" valueReference="1" causality="output" variability="discrete" initial="calculated" description="bounces so far">
      <Integer/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="label_length" valueReference="2" causality="output" variability="discrete" initial="calculated" description="length of label">
      <Integer/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="sticky" valueReference="0" causality="input" variability="discrete" description="when true the next bounce stops the ball">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="label" valueReference="0" causality="input" variability="discrete" description="a name (its length is label_length)">
      <String start="ball"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="3"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
    </Outputs>
    <Derivatives>
      <Unknown index="2"/>
      <Unknown index="4"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="2"/>
      <Unknown index="4"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
