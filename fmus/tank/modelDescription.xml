<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="tank" guid="{5e1d2c3b-7a8f-4e60-9b1c-0d2e3f4a5b6c}"
  description="Draining tank that ends its simulation when it runs dry (fmi2DoStep discard + fmi2Terminated)"
  generationTool="hil (hand-written C)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="tank" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="tank.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m2"><BaseUnit m="2"/></Unit>
    <Unit name="m3/s"><BaseUnit m="3" s="-1"/></Unit>
    <Unit name="m2.5/s"><BaseUnit m="2" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors: invalid parameters or inputs, misuse"/>
    <Category name="logEvents" description="the end of the simulation"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="q_in" valueReference="0" causality="input" variability="continuous" description="inflow">
      <Real unit="m3/s" start="0.0"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="h" valueReference="1" causality="output" variability="continuous" initial="calculated" description="level">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="q_out" valueReference="2" causality="output" variability="continuous" initial="calculated" description="outflow k sqrt(h)">
      <Real unit="m3/s"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="A" valueReference="3" causality="parameter" variability="fixed" description="cross-section">
      <Real unit="m2" start="1.0"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="k" valueReference="4" causality="parameter" variability="fixed" description="outflow coefficient">
      <Real unit="m2.5/s" start="0.5"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="h_start" valueReference="5" causality="parameter" variability="fixed" description="initial level">
      <Real unit="m" start="0.01"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="h_dry" valueReference="6" causality="parameter" variability="fixed" description="the level at which the tank counts as dry: the simulation ends">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="h_max" valueReference="7" causality="parameter" variability="fixed" description="maximum internal RK4 step">
      <Real unit="s" start="0.0001"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2" dependencies="6"/>
      <Unknown index="3" dependencies="5 6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
