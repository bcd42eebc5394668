<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="dual_arms" guid="{a0b3b72f-f8bb-5f0b-bcae-3896e218eff3}"
  description="Two position-servoed arms clamping an object (stick) along y, spring-damper grips (Huang &amp; Ishibashi 2024 task), RK4"
  generationTool="hil (hand-written C)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="dual_arms" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="dual_arms.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors: invalid parameters or inputs, misuse"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="y1_cmd" valueReference="0" causality="input" variability="continuous"
      description="position command of arm 1">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="y2_cmd" valueReference="1" causality="input" variability="continuous"
      description="position command of arm 2 (S_t of the paper)">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="F1_cmd" valueReference="2" causality="input" variability="continuous"
      description="feed-forward actuator force of arm 1 (+y)">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="F2_cmd" valueReference="3" causality="input" variability="continuous"
      description="feed-forward actuator force of arm 2 (+y)">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="y1" valueReference="4" causality="output" variability="continuous"
      description="arm 1 tip position">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="v1" valueReference="5" causality="output" variability="continuous"
      description="arm 1 tip velocity">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="y2" valueReference="6" causality="output" variability="continuous"
      description="arm 2 tip position">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="v2" valueReference="7" causality="output" variability="continuous"
      description="arm 2 tip velocity">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="y_o" valueReference="8" causality="output" variability="continuous"
      description="object position">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="v_o" valueReference="9" causality="output" variability="continuous"
      description="object velocity">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="F_1" valueReference="10" causality="output" variability="continuous"
      description="force of arm 1 on the object (+y)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="F_2" valueReference="11" causality="output" variability="continuous"
      description="force of arm 2 on the object (+y)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="F_squeeze" valueReference="12" causality="output" variability="continuous"
      description="grip squeeze (F_1 - F_2)/2; positive when the arms press the object together">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="F_sensor" valueReference="13" causality="output" variability="continuous"
      description="force on arm 2's flange along y, -F_2 (the force sensor of the paper)">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="m1" valueReference="14" causality="parameter" variability="fixed" initial="exact"
      description="effective moving mass of arm 1 (chosen)">
      <Real unit="kg" start="2.0"/>
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="m2" valueReference="15" causality="parameter" variability="fixed" initial="exact"
      description="effective moving mass of arm 2 (chosen)">
      <Real unit="kg" start="2.0"/>
    </ScalarVariable>
    <!-- 17 --><ScalarVariable name="m_o" valueReference="16" causality="parameter" variability="fixed" initial="exact"
      description="object (wooden stick) mass (chosen)">
      <Real unit="kg" start="0.2"/>
    </ScalarVariable>
    <!-- 18 --><ScalarVariable name="k1" valueReference="17" causality="parameter" variability="tunable" initial="exact"
      description="grip stiffness arm 1 - object (chosen: k1, k2 in series = 0.5 N/mm, digest 5.3)">
      <Real unit="N/m" start="1000.0"/>
    </ScalarVariable>
    <!-- 19 --><ScalarVariable name="k2" valueReference="18" causality="parameter" variability="tunable" initial="exact"
      description="grip stiffness arm 2 - object (chosen)">
      <Real unit="N/m" start="1000.0"/>
    </ScalarVariable>
    <!-- 20 --><ScalarVariable name="b1" valueReference="19" causality="parameter" variability="tunable" initial="exact"
      description="grip damping arm 1 - object (chosen: b1, b2 in series = 0.01 N.s/mm)">
      <Real unit="N.s/m" start="20.0"/>
    </ScalarVariable>
    <!-- 21 --><ScalarVariable name="b2" valueReference="20" causality="parameter" variability="tunable" initial="exact"
      description="grip damping arm 2 - object (chosen)">
      <Real unit="N.s/m" start="20.0"/>
    </ScalarVariable>
    <!-- 22 --><ScalarVariable name="Kp1" valueReference="21" causality="parameter" variability="tunable" initial="exact"
      description="position-servo stiffness of arm 1 (chosen: 50 rad/s, critically damped); 0 = force mode">
      <Real unit="N/m" start="5000.0"/>
    </ScalarVariable>
    <!-- 23 --><ScalarVariable name="Kp2" valueReference="22" causality="parameter" variability="tunable" initial="exact"
      description="position-servo stiffness of arm 2 (chosen)">
      <Real unit="N/m" start="5000.0"/>
    </ScalarVariable>
    <!-- 24 --><ScalarVariable name="Kd1" valueReference="23" causality="parameter" variability="tunable" initial="exact"
      description="servo damping of arm 1 to ground (chosen)">
      <Real unit="N.s/m" start="200.0"/>
    </ScalarVariable>
    <!-- 25 --><ScalarVariable name="Kd2" valueReference="24" causality="parameter" variability="tunable" initial="exact"
      description="servo damping of arm 2 to ground (chosen)">
      <Real unit="N.s/m" start="200.0"/>
    </ScalarVariable>
    <!-- 26 --><ScalarVariable name="y1_start" valueReference="25" causality="parameter" variability="fixed" initial="exact"
      description="initial arm 1 position">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 27 --><ScalarVariable name="y2_start" valueReference="26" causality="parameter" variability="fixed" initial="exact"
      description="initial arm 2 position">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 28 --><ScalarVariable name="y_o_start" valueReference="27" causality="parameter" variability="fixed" initial="exact"
      description="initial object position">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 29 --><ScalarVariable name="h_max" valueReference="28" causality="parameter" variability="fixed" initial="exact"
      description="maximum internal RK4 step">
      <Real unit="s" start="0.0001"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
