<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="x3d" guid="{7d3a5c1e-9b2f-4e61-8a47-3f0c2d9e6b18}"
  description="X3D quadrotor (Shakeel et al. 2022): rate-command (profile 0) or rotor-level 6-DOF (profile 1); world ENU, body FLU; IMU with seeded noise; ground contact at z = 0"
  generationTool="hand-written (hil)" version="1.0.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="x3d" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"
    canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="false" canBeInstantiatedOnlyOncePerProcess="false">
    <SourceFiles>
      <File name="x3d.c"/>
    </SourceFiles>
  </CoSimulation>
  <UnitDefinitions>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.m.s2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N.s2"><BaseUnit kg="1" m="1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="kg/s"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors (always reported)"/>
    <Category name="logStatusWarning" description="warnings"/>
    <Category name="logCalls" description="initialization summary"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>
  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="thrust_cmd" valueReference="0" causality="input" variability="continuous" description="profile 0: collective thrust command along +z_B (saturated to [0, thrust_max])">
      <Real unit="N" start="0"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="p_cmd" valueReference="1" causality="input" variability="continuous" description="profile 0: body roll-rate command about +x_B (FLU)">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="q_cmd" valueReference="2" causality="input" variability="continuous" description="profile 0: body pitch-rate command about +y_B (FLU)">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="r_cmd" valueReference="3" causality="input" variability="continuous" description="profile 0: body yaw-rate command about +z_B (FLU)">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="w1_cmd" valueReference="4" causality="input" variability="continuous" description="profile 1: rotor 1 speed command (clipped to [0, w_max]); rotor 1 at +x_B, spins about +z_B">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="w2_cmd" valueReference="5" causality="input" variability="continuous" description="profile 1: rotor 2 speed command (clipped to [0, w_max]); rotor 2 at +y_B, spins about -z_B">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="w3_cmd" valueReference="6" causality="input" variability="continuous" description="profile 1: rotor 3 speed command (clipped to [0, w_max]); rotor 3 at -x_B, spins about +z_B">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="w4_cmd" valueReference="7" causality="input" variability="continuous" description="profile 1: rotor 4 speed command (clipped to [0, w_max]); rotor 4 at -y_B, spins about -z_B">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="x" valueReference="10" causality="output" variability="continuous" initial="calculated" description="position x, world ENU (east)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="y" valueReference="11" causality="output" variability="continuous" initial="calculated" description="position y, world ENU (north)">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="z" valueReference="12" causality="output" variability="continuous" initial="calculated" description="position z, world ENU (up); ground at z = 0">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="vx" valueReference="13" causality="output" variability="continuous" initial="calculated" description="velocity x, world ENU">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="vy" valueReference="14" causality="output" variability="continuous" initial="calculated" description="velocity y, world ENU">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="vz" valueReference="15" causality="output" variability="continuous" initial="calculated" description="velocity z, world ENU">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="roll" valueReference="16" causality="output" variability="continuous" initial="calculated" description="roll phi (Z-Y-X Euler, body FLU to world ENU)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="pitch" valueReference="17" causality="output" variability="continuous" initial="calculated" description="pitch theta (Z-Y-X Euler; positive = nose down in ENU/FLU)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="yaw" valueReference="18" causality="output" variability="continuous" initial="calculated" description="yaw psi (Z-Y-X Euler, about world +z, from +x east), wrapped to (-pi, pi]">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="qw" valueReference="19" causality="output" variability="continuous" initial="calculated" description="attitude quaternion, scalar part (body FLU -> world ENU)">
      <Real/>
    </ScalarVariable>
    <!-- 19 -->
    <ScalarVariable name="qx" valueReference="20" causality="output" variability="continuous" initial="calculated" description="attitude quaternion x">
      <Real/>
    </ScalarVariable>
    <!-- 20 -->
    <ScalarVariable name="qy" valueReference="21" causality="output" variability="continuous" initial="calculated" description="attitude quaternion y">
      <Real/>
    </ScalarVariable>
    <!-- 21 -->
    <ScalarVariable name="qz" valueReference="22" causality="output" variability="continuous" initial="calculated" description="attitude quaternion z">
      <Real/>
    </ScalarVariable>
    <!-- 22 -->
    <ScalarVariable name="p" valueReference="23" causality="output" variability="continuous" initial="calculated" description="body rate about +x_B (FLU), ground truth">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 23 -->
    <ScalarVariable name="q" valueReference="24" causality="output" variability="continuous" initial="calculated" description="body rate about +y_B (FLU), ground truth">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 24 -->
    <ScalarVariable name="r" valueReference="25" causality="output" variability="continuous" initial="calculated" description="body rate about +z_B (FLU), ground truth">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 25 -->
    <ScalarVariable name="ax" valueReference="26" causality="output" variability="continuous" initial="calculated" description="IMU accelerometer, specific force along +x_B (FLU), with bias and noise">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- 26 -->
    <ScalarVariable name="ay" valueReference="27" causality="output" variability="continuous" initial="calculated" description="IMU accelerometer, specific force along +y_B (FLU), with bias and noise">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- 27 -->
    <ScalarVariable name="az" valueReference="28" causality="output" variability="continuous" initial="calculated" description="IMU accelerometer, specific force along +z_B (FLU), with bias and noise (+g at rest)">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- 28 -->
    <ScalarVariable name="gx" valueReference="29" causality="output" variability="continuous" initial="calculated" description="IMU gyro about +x_B (FLU), with bias and noise">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 29 -->
    <ScalarVariable name="gy" valueReference="30" causality="output" variability="continuous" initial="calculated" description="IMU gyro about +y_B (FLU), with bias and noise">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 30 -->
    <ScalarVariable name="gz" valueReference="31" causality="output" variability="continuous" initial="calculated" description="IMU gyro about +z_B (FLU), with bias and noise">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 31 -->
    <ScalarVariable name="thrust" valueReference="32" causality="output" variability="continuous" initial="calculated" description="total rotor thrust along +z_B">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- 32 -->
    <ScalarVariable name="w1" valueReference="33" causality="output" variability="continuous" initial="calculated" description="profile 1: rotor 1 speed (0 in profile 0)">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 33 -->
    <ScalarVariable name="w2" valueReference="34" causality="output" variability="continuous" initial="calculated" description="profile 1: rotor 2 speed">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 34 -->
    <ScalarVariable name="w3" valueReference="35" causality="output" variability="continuous" initial="calculated" description="profile 1: rotor 3 speed">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 35 -->
    <ScalarVariable name="w4" valueReference="36" causality="output" variability="continuous" initial="calculated" description="profile 1: rotor 4 speed">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- 36 -->
    <ScalarVariable name="mass" valueReference="50" causality="parameter" variability="fixed" initial="exact" description="vehicle mass (Table 2)">
      <Real unit="kg" start="0.54"/>
    </ScalarVariable>
    <!-- 37 -->
    <ScalarVariable name="g" valueReference="51" causality="parameter" variability="fixed" initial="exact" description="gravity (Table 2)">
      <Real unit="m/s2" start="9.807"/>
    </ScalarVariable>
    <!-- 38 -->
    <ScalarVariable name="arm_length" valueReference="52" causality="parameter" variability="fixed" initial="exact" description="rotor arm length, centre to rotor axis (Table 2)">
      <Real unit="m" start="0.225"/>
    </ScalarVariable>
    <!-- 39 -->
    <ScalarVariable name="Ixx" valueReference="53" causality="parameter" variability="fixed" initial="exact" description="inertia about x_B (OS4, Bouabdallah 2007; Table 2 gives 0.022); profile 1">
      <Real unit="kg.m2" start="6.228e-3"/>
    </ScalarVariable>
    <!-- 40 -->
    <ScalarVariable name="Iyy" valueReference="54" causality="parameter" variability="fixed" initial="exact" description="inertia about y_B (OS4; Table 2 gives 0.022); profile 1">
      <Real unit="kg.m2" start="6.228e-3"/>
    </ScalarVariable>
    <!-- 41 -->
    <ScalarVariable name="Izz" valueReference="55" causality="parameter" variability="fixed" initial="exact" description="inertia about z_B (OS4; Table 2 gives 0.0018); profile 1">
      <Real unit="kg.m2" start="1.121e-2"/>
    </ScalarVariable>
    <!-- 42 -->
    <ScalarVariable name="k_thrust" valueReference="56" causality="parameter" variability="fixed" initial="exact" description="rotor thrust coefficient b, T_i = b w_i^2 (OS4)">
      <Real unit="N.s2" start="3.13e-5"/>
    </ScalarVariable>
    <!-- 43 -->
    <ScalarVariable name="k_drag" valueReference="57" causality="parameter" variability="fixed" initial="exact" description="rotor drag-torque coefficient d, Q_i = d w_i^2 (OS4); profile 1">
      <Real unit="N.m.s2" start="7.5e-7"/>
    </ScalarVariable>
    <!-- 44 -->
    <ScalarVariable name="J_rotor" valueReference="58" causality="parameter" variability="fixed" initial="exact" description="rotor inertia about its axis (OS4); profile 1">
      <Real unit="kg.m2" start="6e-5"/>
    </ScalarVariable>
    <!-- 45 -->
    <ScalarVariable name="tau_motor" valueReference="59" causality="parameter" variability="fixed" initial="exact" description="rotor speed first-order time constant (assumed); 0 = instantaneous; profile 1">
      <Real unit="s" start="0.02"/>
    </ScalarVariable>
    <!-- 46 -->
    <ScalarVariable name="w_max" valueReference="60" causality="parameter" variability="fixed" initial="exact" description="maximum rotor speed (thrust-to-weight 2); profile 1">
      <Real unit="rad/s" start="290.9"/>
    </ScalarVariable>
    <!-- 47 -->
    <ScalarVariable name="drag_x" valueReference="61" causality="parameter" variability="fixed" initial="exact" description="linear translational drag along world x">
      <Real unit="kg/s" start="0"/>
    </ScalarVariable>
    <!-- 48 -->
    <ScalarVariable name="drag_y" valueReference="62" causality="parameter" variability="fixed" initial="exact" description="linear translational drag along world y">
      <Real unit="kg/s" start="0"/>
    </ScalarVariable>
    <!-- 49 -->
    <ScalarVariable name="drag_z" valueReference="63" causality="parameter" variability="fixed" initial="exact" description="linear translational drag along world z (= -I_f of the paper's Eq. 12)">
      <Real unit="kg/s" start="0"/>
    </ScalarVariable>
    <!-- 50 -->
    <ScalarVariable name="k_omega" valueReference="64" causality="parameter" variability="fixed" initial="exact" description="rate-command scale K_omega of Eq. 9; profile 0">
      <Real start="1"/>
    </ScalarVariable>
    <!-- 51 -->
    <ScalarVariable name="tau_rate" valueReference="65" causality="parameter" variability="fixed" initial="exact" description="onboard rate-loop first-order lag; 0 = ideal (the paper's Eq. 9); profile 0">
      <Real unit="s" start="0"/>
    </ScalarVariable>
    <!-- 52 -->
    <ScalarVariable name="rate_max_pq" valueReference="66" causality="parameter" variability="fixed" initial="exact" description="roll/pitch-rate command saturation (Eq. 17); profile 0">
      <Real unit="rad/s" start="3.5"/>
    </ScalarVariable>
    <!-- 53 -->
    <ScalarVariable name="rate_max_r" valueReference="67" causality="parameter" variability="fixed" initial="exact" description="yaw-rate command saturation (Eq. 17); profile 0">
      <Real unit="rad/s" start="1.75"/>
    </ScalarVariable>
    <!-- 54 -->
    <ScalarVariable name="thrust_max" valueReference="68" causality="parameter" variability="fixed" initial="exact" description="thrust command saturation, about 2 m g (Eq. 18); profile 0">
      <Real unit="N" start="10.59"/>
    </ScalarVariable>
    <!-- 55 -->
    <ScalarVariable name="x0" valueReference="69" causality="parameter" variability="fixed" initial="exact" description="initial position x, world ENU">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- 56 -->
    <ScalarVariable name="y0" valueReference="70" causality="parameter" variability="fixed" initial="exact" description="initial position y, world ENU">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- 57 -->
    <ScalarVariable name="z0" valueReference="71" causality="parameter" variability="fixed" initial="exact" description="initial altitude, world ENU (0 = landed)">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- 58 -->
    <ScalarVariable name="vx0" valueReference="72" causality="parameter" variability="fixed" initial="exact" description="initial velocity x, world ENU">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- 59 -->
    <ScalarVariable name="vy0" valueReference="73" causality="parameter" variability="fixed" initial="exact" description="initial velocity y, world ENU">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- 60 -->
    <ScalarVariable name="vz0" valueReference="74" causality="parameter" variability="fixed" initial="exact" description="initial velocity z, world ENU">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- 61 -->
    <ScalarVariable name="roll0" valueReference="75" causality="parameter" variability="fixed" initial="exact" description="initial roll">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 62 -->
    <ScalarVariable name="pitch0" valueReference="76" causality="parameter" variability="fixed" initial="exact" description="initial pitch">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 63 -->
    <ScalarVariable name="yaw0" valueReference="77" causality="parameter" variability="fixed" initial="exact" description="initial yaw">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- 64 -->
    <ScalarVariable name="max_substep" valueReference="78" causality="parameter" variability="fixed" initial="exact" description="largest internal RK4 step; a communication step h uses ceil(h/max_substep) equal substeps">
      <Real unit="s" start="1e-3"/>
    </ScalarVariable>
    <!-- 65 -->
    <ScalarVariable name="accel_bias_x" valueReference="80" causality="parameter" variability="tunable" initial="exact" description="accelerometer bias x_B">
      <Real unit="m/s2" start="0"/>
    </ScalarVariable>
    <!-- 66 -->
    <ScalarVariable name="accel_bias_y" valueReference="81" causality="parameter" variability="tunable" initial="exact" description="accelerometer bias y_B">
      <Real unit="m/s2" start="0"/>
    </ScalarVariable>
    <!-- 67 -->
    <ScalarVariable name="accel_bias_z" valueReference="82" causality="parameter" variability="tunable" initial="exact" description="accelerometer bias z_B">
      <Real unit="m/s2" start="0"/>
    </ScalarVariable>
    <!-- 68 -->
    <ScalarVariable name="gyro_bias_x" valueReference="83" causality="parameter" variability="tunable" initial="exact" description="gyro bias x_B">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 69 -->
    <ScalarVariable name="gyro_bias_y" valueReference="84" causality="parameter" variability="tunable" initial="exact" description="gyro bias y_B">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 70 -->
    <ScalarVariable name="gyro_bias_z" valueReference="85" causality="parameter" variability="tunable" initial="exact" description="gyro bias z_B">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 71 -->
    <ScalarVariable name="accel_noise_std" valueReference="86" causality="parameter" variability="tunable" initial="exact" description="accelerometer white-noise standard deviation per sample (one sample per fmi2DoStep)">
      <Real unit="m/s2" start="0" min="0"/>
    </ScalarVariable>
    <!-- 72 -->
    <ScalarVariable name="gyro_noise_std" valueReference="87" causality="parameter" variability="tunable" initial="exact" description="gyro white-noise standard deviation per sample (one sample per fmi2DoStep)">
      <Real unit="rad/s" start="0" min="0"/>
    </ScalarVariable>
    <!-- 73 -->
    <ScalarVariable name="profile" valueReference="100" causality="parameter" variability="fixed" initial="exact" description="0 = rate-command model (paper, onboard rate loop); 1 = rotor-level 6-DOF">
      <Integer start="0" min="0" max="1"/>
    </ScalarVariable>
    <!-- 74 -->
    <ScalarVariable name="seed" valueReference="101" causality="parameter" variability="fixed" initial="exact" description="IMU noise PRNG seed (xorshift64* + Box-Muller)">
      <Integer start="1"/>
    </ScalarVariable>
    <!-- 75 -->
    <ScalarVariable name="on_ground" valueReference="120" causality="output" variability="discrete" initial="calculated" description="true while resting on the ground (z = 0)">
      <Boolean/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies=""/>
      <Unknown index="17" dependencies=""/>
      <Unknown index="18" dependencies=""/>
      <Unknown index="19" dependencies=""/>
      <Unknown index="20" dependencies=""/>
      <Unknown index="21" dependencies=""/>
      <Unknown index="22" dependencies=""/>
      <Unknown index="23" dependencies=""/>
      <Unknown index="24" dependencies=""/>
      <Unknown index="25" dependencies=""/>
      <Unknown index="26" dependencies=""/>
      <Unknown index="27" dependencies=""/>
      <Unknown index="28" dependencies=""/>
      <Unknown index="29" dependencies=""/>
      <Unknown index="30" dependencies=""/>
      <Unknown index="31" dependencies=""/>
      <Unknown index="32" dependencies=""/>
      <Unknown index="33" dependencies=""/>
      <Unknown index="34" dependencies=""/>
      <Unknown index="35" dependencies=""/>
      <Unknown index="75" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="9"/>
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
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="75"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
