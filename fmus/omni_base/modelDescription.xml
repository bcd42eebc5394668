<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="omni_base" guid="{303786a9-512e-54a8-8d0c-9cb95f3fbb03}"
  description="Three-wheeled omnidirectional base (Palacin et al. 2022, APR-02): wheel speeds -&gt; world pose, exact-arc integration"
  generationTool="hil (hand-written C)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="omni_base" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="omni_base.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors: invalid parameters or inputs, misuse"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="omega_a" valueReference="0" causality="input" variability="continuous"
      description="angular speed of wheel a (front-left, delta_a)">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="omega_b" valueReference="1" causality="input" variability="continuous"
      description="angular speed of wheel b (rear, delta_b)">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="omega_c" valueReference="2" causality="input" variability="continuous"
      description="angular speed of wheel c (front-right, delta_c)">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="x" valueReference="3" causality="output" variability="continuous"
      description="position x in the world frame">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="y" valueReference="4" causality="output" variability="continuous"
      description="position y in the world frame">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="psi" valueReference="5" causality="output" variability="continuous"
      description="heading (yaw) in the world frame, CCW positive, unwrapped">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="vx_b" valueReference="6" causality="output" variability="continuous"
      description="body-frame velocity along X_R (front)">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="vy_b" valueReference="7" causality="output" variability="continuous"
      description="body-frame velocity along Y_R (left)">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="yaw_rate" valueReference="8" causality="output" variability="continuous"
      description="yaw rate">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="vx" valueReference="9" causality="output" variability="continuous"
      description="world-frame velocity x">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="vy" valueReference="10" causality="output" variability="continuous"
      description="world-frame velocity y">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="L_a" valueReference="11" causality="parameter" variability="fixed" initial="exact"
      description="distance centre-&gt;wheel a (paper R_a, nominal 0.195 m)">
      <Real unit="m" start="0.195"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="L_b" valueReference="12" causality="parameter" variability="fixed" initial="exact"
      description="distance centre-&gt;wheel b (paper R_b, nominal 0.195 m)">
      <Real unit="m" start="0.195"/>
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="L_c" valueReference="13" causality="parameter" variability="fixed" initial="exact"
      description="distance centre-&gt;wheel c (paper R_c, nominal 0.195 m)">
      <Real unit="m" start="0.195"/>
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="r_a" valueReference="14" causality="parameter" variability="fixed" initial="exact"
      description="radius of wheel a (paper r_a, nominal 0.148 m)">
      <Real unit="m" start="0.148"/>
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="r_b" valueReference="15" causality="parameter" variability="fixed" initial="exact"
      description="radius of wheel b (paper r_b, nominal 0.148 m)">
      <Real unit="m" start="0.148"/>
    </ScalarVariable>
    <!-- 17 --><ScalarVariable name="r_c" valueReference="16" causality="parameter" variability="fixed" initial="exact"
      description="radius of wheel c (paper r_c, nominal 0.148 m)">
      <Real unit="m" start="0.148"/>
    </ScalarVariable>
    <!-- 18 --><ScalarVariable name="delta_a" valueReference="17" causality="parameter" variability="fixed" initial="exact"
      description="angular position of wheel a in the robot frame (paper 60 deg)">
      <Real unit="rad" start="1.0471975511965976"/>
    </ScalarVariable>
    <!-- 19 --><ScalarVariable name="delta_b" valueReference="18" causality="parameter" variability="fixed" initial="exact"
      description="angular position of wheel b in the robot frame (paper 180 deg)">
      <Real unit="rad" start="3.141592653589793"/>
    </ScalarVariable>
    <!-- 20 --><ScalarVariable name="delta_c" valueReference="19" causality="parameter" variability="fixed" initial="exact"
      description="angular position of wheel c in the robot frame (paper 300 deg)">
      <Real unit="rad" start="5.235987755982989"/>
    </ScalarVariable>
    <!-- 21 --><ScalarVariable name="x_start" valueReference="20" causality="parameter" variability="fixed" initial="exact"
      description="initial x">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 22 --><ScalarVariable name="y_start" valueReference="21" causality="parameter" variability="fixed" initial="exact"
      description="initial y">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 23 --><ScalarVariable name="psi_start" valueReference="22" causality="parameter" variability="fixed" initial="exact"
      description="initial heading">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 24 --><ScalarVariable name="h_max" valueReference="23" causality="parameter" variability="fixed" initial="exact"
      description="maximum internal step (exact arc per substep, so only output timing depends on it)">
      <Real unit="s" start="0.001"/>
    </ScalarVariable>
    <!-- 25 --><ScalarVariable name="phi_a" valueReference="24" causality="output" variability="continuous"
      description="angle of wheel a (integral of omega_a; what its encoder measures)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 26 --><ScalarVariable name="phi_b" valueReference="25" causality="output" variability="continuous"
      description="angle of wheel b">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 27 --><ScalarVariable name="phi_c" valueReference="26" causality="output" variability="continuous"
      description="angle of wheel c">
      <Real unit="rad"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
