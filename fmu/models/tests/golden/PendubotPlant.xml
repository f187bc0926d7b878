<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PendubotPlant" guid="{7b8d0d41-8797-8e8f-fc23-313f3be0c69f}" description="The Pendubot of Ramirez-Neria et al. (IEEE Access 2021): model (1), RK4" generationTool="pendubot-adrc modeldesc 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="PendubotPlant" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="N.m.s/rad">
      <BaseUnit kg="1" m="2" s="-1" rad="-1"/>
    </Unit>
    <Unit name="J">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors: illegal call sequences, refused values, steps and states (on by default)"/>
    <Category name="logStatusWarning" description="Warnings (follows loggingOn)"/>
    <Category name="logCalls" description="Every fmi2 function call (follows loggingOn)"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="50.0" stepSize="0.001"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="tau1" valueReference="0" causality="input" variability="continuous" description="Torque on joint 1, held over the step">
      <Real start="0.0" unit="N.m"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="tau2_disturbance" valueReference="1" causality="input" variability="continuous" description="Disturbance torque on joint 2 (the pushes on link 2), held over the step">
      <Real start="0.0" unit="N.m"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="theta1" valueReference="2" causality="output" variability="continuous" initial="calculated" description="Angle of link 1 from the horizontal">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="theta2" valueReference="3" causality="output" variability="continuous" initial="calculated" description="Angle of link 2 relative to link 1">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="omega1" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Rate of theta1">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="omega2" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Rate of theta2">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="energy" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Total energy: kinetic plus potential">
      <Real unit="J"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="m1" valueReference="7" causality="parameter" variability="fixed" initial="exact" description="Mass of link 1">
      <Real start="1.64" unit="kg" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="l1" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="Length of link 1">
      <Real start="0.33" unit="m" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="lc1" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="Distance from joint 1 to the centre of mass of link 1">
      <Real start="0.165" unit="m" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="I1" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia of link 1 about its centre of mass">
      <Real start="0.0481" unit="kg.m2" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="m2" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="Mass of link 2">
      <Real start="0.141" unit="kg" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="l2" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="Length of link 2">
      <Real start="0.55" unit="m" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="lc2" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="Distance from joint 2 to the centre of mass of link 2">
      <Real start="0.275" unit="m" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="I2" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia of link 2 about its centre of mass">
      <Real start="0.0036" unit="kg.m2" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="g" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="Gravitational acceleration">
      <Real start="9.81" unit="m/s2" min="0.1" max="100.0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="viscous1" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="Viscous friction of joint 1">
      <Real start="0.0" unit="N.m.s/rad" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="viscous2" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="Viscous friction of joint 2">
      <Real start="0.0" unit="N.m.s/rad" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="coulomb1" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="Coulomb friction of joint 1">
      <Real start="0.0" unit="N.m" min="0.0" max="1000.0"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="coulomb2" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="Coulomb friction of joint 2">
      <Real start="0.0" unit="N.m" min="0.0" max="1000.0"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="coulomb_velocity" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="Rate over which the Coulomb term is smoothed (tanh)">
      <Real start="0.001" unit="rad/s" min="1e-6" max="1000.0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="torque_limit" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="Actuator saturation |tau1| &lt;= torque_limit; 0: none">
      <Real start="0.0" unit="N.m" min="0.0" max="10000.0"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="theta1_initial" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="Initial theta1 (upright: pi/2)">
      <Real start="1.5707963267948966" unit="rad" min="-25.132741228718345" max="25.132741228718345"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="theta2_initial" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="Initial theta2 (upright: 0)">
      <Real start="0.0" unit="rad" min="-25.132741228718345" max="25.132741228718345"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="omega1_initial" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Initial rate of theta1">
      <Real start="0.0" unit="rad/s" min="-1000.0" max="1000.0"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="omega2_initial" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="Initial rate of theta2">
      <Real start="0.0" unit="rad/s" min="-1000.0" max="1000.0"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="substeps" valueReference="0" causality="parameter" variability="fixed" initial="exact" description="RK4 sub-steps per communication step, 1 to 1000">
      <Integer start="4" min="1" max="1000"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
