<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="odometer_deck" guid="{2e3ee1e2-45c7-5c9f-80d0-6d58c341d7af}"
  description="Orthogonal-wheel odometer (4 passive omni wheels) on a floating deck (Lu et al. 2021)"
  generationTool="hil (hand-written C)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="odometer_deck" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true" canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="odometer_deck.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="Hz"><BaseUnit s="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors: invalid parameters or inputs, misuse"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="vx" valueReference="0" causality="input" variability="continuous"
      description="chassis velocity relative to the deck, along the deck x axis (deck frame)">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 2 --><ScalarVariable name="vy" valueReference="1" causality="input" variability="continuous"
      description="chassis velocity relative to the deck, along the deck y axis (deck frame)">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 3 --><ScalarVariable name="wz" valueReference="2" causality="input" variability="continuous"
      description="chassis yaw rate relative to the deck (about the deck normal)">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 4 --><ScalarVariable name="heave" valueReference="3" causality="input" variability="continuous"
      description="deck heave: vertical position of the deck origin in the world">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 5 --><ScalarVariable name="roll" valueReference="4" causality="input" variability="continuous"
      description="deck roll (ZYX Euler, about the deck x axis)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 6 --><ScalarVariable name="pitch" valueReference="5" causality="input" variability="continuous"
      description="deck pitch (ZYX Euler, about the deck y axis)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 7 --><ScalarVariable name="deck_vx" valueReference="6" causality="input" variability="continuous"
      description="horizontal deck velocity, world x">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 8 --><ScalarVariable name="deck_vy" valueReference="7" causality="input" variability="continuous"
      description="horizontal deck velocity, world y">
      <Real unit="m/s" start="0.0"/>
    </ScalarVariable>
    <!-- 9 --><ScalarVariable name="deck_yaw_rate" valueReference="8" causality="input" variability="continuous"
      description="deck yaw rate (ZYX Euler yaw rate)">
      <Real unit="rad/s" start="0.0"/>
    </ScalarVariable>
    <!-- 10 --><ScalarVariable name="phi_1" valueReference="9" causality="output" variability="continuous"
      description="rotation angle of passive wheel 1 (encoder angle, unwrapped)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 11 --><ScalarVariable name="phi_2" valueReference="10" causality="output" variability="continuous"
      description="rotation angle of passive wheel 2 (encoder angle, unwrapped)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 12 --><ScalarVariable name="phi_3" valueReference="11" causality="output" variability="continuous"
      description="rotation angle of passive wheel 3 (encoder angle, unwrapped)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 13 --><ScalarVariable name="phi_4" valueReference="12" causality="output" variability="continuous"
      description="rotation angle of passive wheel 4 (encoder angle, unwrapped)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 14 --><ScalarVariable name="x_rel" valueReference="13" causality="output" variability="continuous"
      description="chassis centre x in the deck frame (paper's ground truth, relative to the deck)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 15 --><ScalarVariable name="y_rel" valueReference="14" causality="output" variability="continuous"
      description="chassis centre y in the deck frame">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 16 --><ScalarVariable name="psi_rel" valueReference="15" causality="output" variability="continuous"
      description="chassis heading relative to the deck, CCW positive">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 17 --><ScalarVariable name="x_w" valueReference="16" causality="output" variability="continuous"
      description="chassis centre x in the world (what a VIVE tracker sees)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 18 --><ScalarVariable name="y_w" valueReference="17" causality="output" variability="continuous"
      description="chassis centre y in the world">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 19 --><ScalarVariable name="z_w" valueReference="18" causality="output" variability="continuous"
      description="chassis centre z in the world">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 20 --><ScalarVariable name="psi_w" valueReference="19" causality="output" variability="continuous"
      description="chassis heading in the world (horizontal projection of its x axis)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 21 --><ScalarVariable name="gyro_z" valueReference="20" causality="output" variability="continuous"
      description="world-vertical angular rate of the chassis (an ideal yaw gyro)">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 22 --><ScalarVariable name="slope" valueReference="21" causality="output" variability="continuous"
      description="deck inclination acos(cos(roll)*cos(pitch))">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 23 --><ScalarVariable name="contact" valueReference="22" causality="output" variability="continuous"
      description="1 when the wheels roll on the deck, 0 when slope &gt; slope_max (wheels slip, stop counting)">
      <Real/>
    </ScalarVariable>
    <!-- 24 --><ScalarVariable name="r_1" valueReference="23" causality="parameter" variability="fixed" initial="exact"
      description="radius of wheel 1 (front); paper: R = 25.4 mm">
      <Real unit="m" start="0.0254"/>
    </ScalarVariable>
    <!-- 25 --><ScalarVariable name="r_2" valueReference="24" causality="parameter" variability="fixed" initial="exact"
      description="radius of wheel 2 (right); paper: R = 25.4 mm">
      <Real unit="m" start="0.0254"/>
    </ScalarVariable>
    <!-- 26 --><ScalarVariable name="r_3" valueReference="25" causality="parameter" variability="fixed" initial="exact"
      description="radius of wheel 3 (rear); paper: R = 25.4 mm">
      <Real unit="m" start="0.0254"/>
    </ScalarVariable>
    <!-- 27 --><ScalarVariable name="r_4" valueReference="26" causality="parameter" variability="fixed" initial="exact"
      description="radius of wheel 4 (left); paper: R = 25.4 mm">
      <Real unit="m" start="0.0254"/>
    </ScalarVariable>
    <!-- 28 --><ScalarVariable name="L_1" valueReference="27" causality="parameter" variability="fixed" initial="exact"
      description="distance wheel-system centre -&gt; wheel 1 (paper gives no value; chosen)">
      <Real unit="m" start="0.15"/>
    </ScalarVariable>
    <!-- 29 --><ScalarVariable name="L_2" valueReference="28" causality="parameter" variability="fixed" initial="exact"
      description="distance wheel-system centre -&gt; wheel 2 (paper gives no value; chosen)">
      <Real unit="m" start="0.15"/>
    </ScalarVariable>
    <!-- 30 --><ScalarVariable name="L_3" valueReference="29" causality="parameter" variability="fixed" initial="exact"
      description="distance wheel-system centre -&gt; wheel 3 (paper gives no value; chosen)">
      <Real unit="m" start="0.15"/>
    </ScalarVariable>
    <!-- 31 --><ScalarVariable name="L_4" valueReference="30" causality="parameter" variability="fixed" initial="exact"
      description="distance wheel-system centre -&gt; wheel 4 (paper gives no value; chosen)">
      <Real unit="m" start="0.15"/>
    </ScalarVariable>
    <!-- 32 --><ScalarVariable name="beta_1" valueReference="31" causality="parameter" variability="fixed" initial="exact"
      description="angular position of wheel 1 in the chassis frame (wheel 1 front, 2-4 clockwise)">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 33 --><ScalarVariable name="beta_2" valueReference="32" causality="parameter" variability="fixed" initial="exact"
      description="angular position of wheel 2 in the chassis frame (wheel 1 front, 2-4 clockwise)">
      <Real unit="rad" start="-1.5707963267948966"/>
    </ScalarVariable>
    <!-- 34 --><ScalarVariable name="beta_3" valueReference="33" causality="parameter" variability="fixed" initial="exact"
      description="angular position of wheel 3 in the chassis frame (wheel 1 front, 2-4 clockwise)">
      <Real unit="rad" start="3.141592653589793"/>
    </ScalarVariable>
    <!-- 35 --><ScalarVariable name="beta_4" valueReference="34" causality="parameter" variability="fixed" initial="exact"
      description="angular position of wheel 4 in the chassis frame (wheel 1 front, 2-4 clockwise)">
      <Real unit="rad" start="1.5707963267948966"/>
    </ScalarVariable>
    <!-- 36 --><ScalarVariable name="s_1" valueReference="35" causality="parameter" variability="fixed" initial="exact"
      description="encoder sign of wheel 1 (+1: positive for CCW-tangential rolling, convention A)">
      <Real start="1.0"/>
    </ScalarVariable>
    <!-- 37 --><ScalarVariable name="s_2" valueReference="36" causality="parameter" variability="fixed" initial="exact"
      description="encoder sign of wheel 2 (+1: positive for CCW-tangential rolling, convention A)">
      <Real start="1.0"/>
    </ScalarVariable>
    <!-- 38 --><ScalarVariable name="s_3" valueReference="37" causality="parameter" variability="fixed" initial="exact"
      description="encoder sign of wheel 3 (+1: positive for CCW-tangential rolling, convention A)">
      <Real start="1.0"/>
    </ScalarVariable>
    <!-- 39 --><ScalarVariable name="s_4" valueReference="38" causality="parameter" variability="fixed" initial="exact"
      description="encoder sign of wheel 4 (+1: positive for CCW-tangential rolling, convention A)">
      <Real start="1.0"/>
    </ScalarVariable>
    <!-- 40 --><ScalarVariable name="cx" valueReference="39" causality="parameter" variability="fixed" initial="exact"
      description="x offset of the wheel-system centre from the chassis centre (chassis frame)">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 41 --><ScalarVariable name="cy" valueReference="40" causality="parameter" variability="fixed" initial="exact"
      description="y offset of the wheel-system centre from the chassis centre (chassis frame)">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 42 --><ScalarVariable name="slope_max" valueReference="41" causality="parameter" variability="fixed" initial="exact"
      description="deck slope above which the wheels lose traction (paper: about 15 deg)">
      <Real unit="rad" start="0.2617993877991494"/>
    </ScalarVariable>
    <!-- 43 --><ScalarVariable name="x_start" valueReference="42" causality="parameter" variability="fixed" initial="exact"
      description="initial x_rel">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 44 --><ScalarVariable name="y_start" valueReference="43" causality="parameter" variability="fixed" initial="exact"
      description="initial y_rel">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 45 --><ScalarVariable name="psi_start" valueReference="44" causality="parameter" variability="fixed" initial="exact"
      description="initial psi_rel">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 46 --><ScalarVariable name="deck_x_start" valueReference="45" causality="parameter" variability="fixed" initial="exact"
      description="initial world x of the deck origin">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 47 --><ScalarVariable name="deck_y_start" valueReference="46" causality="parameter" variability="fixed" initial="exact"
      description="initial world y of the deck origin">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 48 --><ScalarVariable name="deck_psi_start" valueReference="47" causality="parameter" variability="fixed" initial="exact"
      description="initial deck yaw">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 49 --><ScalarVariable name="h_max" valueReference="48" causality="parameter" variability="fixed" initial="exact"
      description="maximum internal step (exact arc per substep)">
      <Real unit="s" start="0.001"/>
    </ScalarVariable>
    <!-- 50 --><ScalarVariable name="deck_x" valueReference="49" causality="output" variability="continuous"
      description="world x of the deck origin (where the platform tracker sits)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 51 --><ScalarVariable name="deck_y" valueReference="50" causality="output" variability="continuous"
      description="world y of the deck origin">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 52 --><ScalarVariable name="deck_z" valueReference="51" causality="output" variability="continuous"
      description="world z of the deck origin (heave)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 53 --><ScalarVariable name="deck_psi" valueReference="52" causality="output" variability="continuous"
      description="deck yaw in the world (heading of its x axis), inputs and waves">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 54 --><ScalarVariable name="deck_roll" valueReference="53" causality="output" variability="continuous"
      description="deck roll, inputs and waves (what the chassis IMU records)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 55 --><ScalarVariable name="deck_pitch" valueReference="54" causality="output" variability="continuous"
      description="deck pitch, inputs and waves">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 56 --><ScalarVariable name="wave_tilt" valueReference="55" causality="parameter" variability="fixed" initial="exact"
      description="the deck's own motion: peak roll and peak pitch">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 57 --><ScalarVariable name="wave_heave" valueReference="56" causality="parameter" variability="fixed" initial="exact"
      description="the deck's own motion: peak heave">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 58 --><ScalarVariable name="wave_shift" valueReference="57" causality="parameter" variability="fixed" initial="exact"
      description="the deck's own motion: peak horizontal displacement per axis">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- 59 --><ScalarVariable name="wave_yaw" valueReference="58" causality="parameter" variability="fixed" initial="exact"
      description="the deck's own motion: peak yaw">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- 60 --><ScalarVariable name="wave_freq" valueReference="59" causality="parameter" variability="fixed" initial="exact"
      description="base frequency of the deck's motion (components 1x, 1.6x, 2.7x)">
      <Real unit="Hz" start="0.2"/>
    </ScalarVariable>
    <!-- 61 --><ScalarVariable name="wave_seed" valueReference="60" causality="parameter" variability="fixed" initial="exact"
      description="phases and frequency spread of the deck's motion (an integer)">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- 62 --><ScalarVariable name="wave_ramp" valueReference="61" causality="parameter" variability="fixed" initial="exact"
      description="roll, pitch and heave grow from 0 over this time (smoothstep)">
      <Real unit="s" start="2.0"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
