<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="dc_motor" guid="{832aa5b6-0ec9-5514-8276-a013513e8212}"
  description="Permanent-magnet DC motor driving a wheel/load: armature R-L circuit + rigid inertia with viscous friction (RK4)"
  generationTool="hil (hand-written C)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="dc_motor" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="dc_motor.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="V"><BaseUnit kg="1" m="2" s="-3" A="-1"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="A"><BaseUnit A="1"/></Unit>
    <Unit name="Ohm"><BaseUnit kg="1" m="2" s="-3" A="-2"/></Unit>
    <Unit name="H"><BaseUnit kg="1" m="2" s="-2" A="-2"/></Unit>
    <Unit name="N.m/A"><BaseUnit kg="1" m="2" s="-2" A="-1"/></Unit>
    <Unit name="V.s/rad"><BaseUnit kg="1" m="2" s="-2" A="-1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors: invalid parameters or inputs, misuse"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="V" valueReference="0" causality="input" variability="continuous"
      description="armature voltage">
      <Real unit="V" start="0.0"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="tau_load" valueReference="1" causality="input" variability="continuous"
      description="external load torque at the shaft, opposing positive rotation">
      <Real unit="N.m" start="0.0"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="omega" valueReference="2" causality="output" variability="continuous"
      description="shaft (wheel) angular speed">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="theta" valueReference="3" causality="output" variability="continuous"
      description="shaft angle, unwrapped">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="i" valueReference="4" causality="output" variability="continuous"
      description="armature current">
      <Real unit="A"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="tau_m" valueReference="5" causality="output" variability="continuous"
      description="motor torque Kt*i">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="R" valueReference="6" causality="parameter" variability="tunable" initial="exact"
      description="armature resistance (chosen: small 12 V geared motor)">
      <Real unit="Ohm" start="2.0"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="L" valueReference="7" causality="parameter" variability="fixed" initial="exact"
      description="armature inductance (chosen)">
      <Real unit="H" start="0.001"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="Kt" valueReference="8" causality="parameter" variability="fixed" initial="exact"
      description="torque constant at the output shaft, gearbox included (chosen)">
      <Real unit="N.m/A" start="0.4"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="Ke" valueReference="9" causality="parameter" variability="fixed" initial="exact"
      description="back-EMF constant at the output shaft (chosen; = Kt in SI for an ideal motor)">
      <Real unit="V.s/rad" start="0.4"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="J" valueReference="10" causality="parameter" variability="fixed" initial="exact"
      description="rotor + gearbox + wheel inertia at the output shaft (chosen)">
      <Real unit="kg.m2" start="0.005"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="b" valueReference="11" causality="parameter" variability="tunable" initial="exact"
      description="viscous friction at the output shaft (chosen)">
      <Real unit="N.m.s/rad" start="0.001"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="omega_start" valueReference="12" causality="parameter" variability="fixed" initial="exact"
      description="initial shaft speed">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="theta_start" valueReference="13" causality="parameter" variability="fixed" initial="exact"
      description="initial shaft angle">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="i_start" valueReference="14" causality="parameter" variability="fixed" initial="exact"
      description="initial armature current">
      <Real unit="A" start="0.0"/>
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="h_max" valueReference="15" causality="parameter" variability="fixed" initial="exact"
      description="maximum internal RK4 step; a doStep of h takes ceil(h/h_max) substeps">
      <Real unit="s" start="0.0001"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
