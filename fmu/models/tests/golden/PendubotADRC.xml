<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="PendubotADRC" guid="{253f4f14-33f2-1904-ed70-cad73e7c2a53}" description="Flatness-based cascade-ESO ADRC for the Pendubot (Ramirez-Neria et al., IEEE Access 2021)" generationTool="pendubot-adrc modeldesc 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="PendubotADRC" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit s="-2" rad="1"/>
    </Unit>
    <Unit name="rad/s4">
      <BaseUnit s="-4" rad="1"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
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
    <ScalarVariable name="theta1" valueReference="0" causality="input" variability="continuous" description="Measured angle of link 1 from the horizontal (upright: pi/2)">
      <Real start="1.5707963267948966" unit="rad"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="theta2" valueReference="1" causality="input" variability="continuous" description="Measured angle of link 2 relative to link 1 (upright: 0)">
      <Real start="0.0" unit="rad"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="flat_reference_in" valueReference="2" causality="input" variability="continuous" description="Reference f* of the flat output, used when external_reference is true">
      <Real start="0.0" unit="rad"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="flat_reference_ddot_in" valueReference="3" causality="input" variability="continuous" description="Second derivative of f*, used when external_reference is true">
      <Real start="0.0" unit="rad/s2"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="tau1" valueReference="4" causality="output" variability="continuous" initial="calculated" description="Torque on joint 1 for this sample, after the torque limit (38)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="flat_output" valueReference="5" causality="output" variability="continuous" initial="calculated" description="Flat output f_delta (6) from the measured angles">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="flat_reference" valueReference="6" causality="output" variability="continuous" initial="calculated" description="Reference f* in force for this sample">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="tracking_error" valueReference="7" causality="output" variability="continuous" initial="calculated" description="Tracking error e_f0 = f_delta - f* (21)">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="disturbance_estimate" valueReference="8" causality="output" variability="continuous" initial="calculated" description="ESO estimate z1 of the total disturbance (23), as used for tau1">
      <Real unit="rad/s4"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="m1" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="Mass of link 1 (controller&apos;s model)">
      <Real start="1.64" unit="kg" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="l1" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="Length of link 1 (controller&apos;s model)">
      <Real start="0.33" unit="m" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="lc1" valueReference="11" causality="parameter" variability="fixed" initial="exact" description="Distance from joint 1 to the centre of mass of link 1 (controller&apos;s model)">
      <Real start="0.165" unit="m" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="I1" valueReference="12" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia of link 1 about its centre of mass (controller&apos;s model)">
      <Real start="0.0481" unit="kg.m2" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="m2" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="Mass of link 2 (controller&apos;s model)">
      <Real start="0.141" unit="kg" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="l2" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="Length of link 2 (controller&apos;s model)">
      <Real start="0.55" unit="m" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="lc2" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="Distance from joint 2 to the centre of mass of link 2 (controller&apos;s model)">
      <Real start="0.275" unit="m" min="0.0" max="10.0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="I2" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia of link 2 about its centre of mass (controller&apos;s model)">
      <Real start="0.0036" unit="kg.m2" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="g" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="Gravitational acceleration (controller&apos;s model)">
      <Real start="9.81" unit="m/s2" min="0.1" max="100.0"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="sample_time" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="Sample period T_s of the controller">
      <Real start="0.001" unit="s" min="1e-6" max="1.0"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="zeta_o" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="Luenberger observer damping zeta_o (30)">
      <Real start="2.0" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="omega_o" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="Luenberger observer natural frequency omega_o (30)">
      <Real start="20.0" unit="rad/s" min="0.0" max="10000.0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="eso_T" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="ESO generalised time constant T = a1/a0 (35)">
      <Real start="10.0" unit="s" min="0.0" max="10000.0"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="eso_a0" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="ESO coefficient a0 (35)">
      <Real start="4.0" min="0.0" max="1000000.0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="eso_alpha1" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="ESO first characteristic ratio alpha1 &gt; 2 (33)">
      <Real start="4.4" min="2.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="zeta_c" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Control-law damping zeta_c (40)">
      <Real start="0.9" min="0.0" max="100.0"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="omega_c" valueReference="25" causality="parameter" variability="fixed" initial="exact" description="Control-law natural frequency omega_c (40)">
      <Real start="6.3" unit="rad/s" min="0.0" max="10000.0"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="torque_limit" valueReference="26" causality="parameter" variability="fixed" initial="exact" description="Symmetric torque limit |tau1| &lt;= torque_limit; 0: no limit">
      <Real start="0.0" unit="N.m" min="0.0" max="10000.0"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="schedule_initial" valueReference="27" causality="parameter" variability="fixed" initial="exact" description="f* before the first segment">
      <Real start="0.0" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="segment1_start" valueReference="28" causality="parameter" variability="fixed" initial="exact" description="Start of rest-to-rest segment 1">
      <Real start="3.5" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="segment1_end" valueReference="29" causality="parameter" variability="fixed" initial="exact" description="End of rest-to-rest segment 1">
      <Real start="5.5" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="segment1_target" valueReference="30" causality="parameter" variability="fixed" initial="exact" description="f* at the end of segment 1">
      <Real start="0.5636777942725959" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="segment2_start" valueReference="31" causality="parameter" variability="fixed" initial="exact" description="Start of rest-to-rest segment 2">
      <Real start="10.5" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="segment2_end" valueReference="32" causality="parameter" variability="fixed" initial="exact" description="End of rest-to-rest segment 2">
      <Real start="12.5" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="segment2_target" valueReference="33" causality="parameter" variability="fixed" initial="exact" description="f* at the end of segment 2">
      <Real start="-0.5636777942725959" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="segment3_start" valueReference="34" causality="parameter" variability="fixed" initial="exact" description="Start of rest-to-rest segment 3">
      <Real start="18.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="segment3_end" valueReference="35" causality="parameter" variability="fixed" initial="exact" description="End of rest-to-rest segment 3">
      <Real start="20.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="segment3_target" valueReference="36" causality="parameter" variability="fixed" initial="exact" description="f* at the end of segment 3">
      <Real start="0.0" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="segment4_start" valueReference="37" causality="parameter" variability="fixed" initial="exact" description="Start of rest-to-rest segment 4">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="segment4_end" valueReference="38" causality="parameter" variability="fixed" initial="exact" description="End of rest-to-rest segment 4">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="segment4_target" valueReference="39" causality="parameter" variability="fixed" initial="exact" description="f* at the end of segment 4">
      <Real start="0.0" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="segment5_start" valueReference="40" causality="parameter" variability="fixed" initial="exact" description="Start of rest-to-rest segment 5">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="segment5_end" valueReference="41" causality="parameter" variability="fixed" initial="exact" description="End of rest-to-rest segment 5">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 43 -->
    <ScalarVariable name="segment5_target" valueReference="42" causality="parameter" variability="fixed" initial="exact" description="f* at the end of segment 5">
      <Real start="0.0" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 44 -->
    <ScalarVariable name="segment6_start" valueReference="43" causality="parameter" variability="fixed" initial="exact" description="Start of rest-to-rest segment 6">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 45 -->
    <ScalarVariable name="segment6_end" valueReference="44" causality="parameter" variability="fixed" initial="exact" description="End of rest-to-rest segment 6">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 46 -->
    <ScalarVariable name="segment6_target" valueReference="45" causality="parameter" variability="fixed" initial="exact" description="f* at the end of segment 6">
      <Real start="0.0" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 47 -->
    <ScalarVariable name="segment7_start" valueReference="46" causality="parameter" variability="fixed" initial="exact" description="Start of rest-to-rest segment 7">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 48 -->
    <ScalarVariable name="segment7_end" valueReference="47" causality="parameter" variability="fixed" initial="exact" description="End of rest-to-rest segment 7">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 49 -->
    <ScalarVariable name="segment7_target" valueReference="48" causality="parameter" variability="fixed" initial="exact" description="f* at the end of segment 7">
      <Real start="0.0" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 50 -->
    <ScalarVariable name="segment8_start" valueReference="49" causality="parameter" variability="fixed" initial="exact" description="Start of rest-to-rest segment 8">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 51 -->
    <ScalarVariable name="segment8_end" valueReference="50" causality="parameter" variability="fixed" initial="exact" description="End of rest-to-rest segment 8">
      <Real start="0.0" unit="s" min="0.0" max="10000000.0"/>
    </ScalarVariable>
    <!-- index 52 -->
    <ScalarVariable name="segment8_target" valueReference="51" causality="parameter" variability="fixed" initial="exact" description="f* at the end of segment 8">
      <Real start="0.0" unit="rad" min="-20.0" max="20.0"/>
    </ScalarVariable>
    <!-- index 53 -->
    <ScalarVariable name="eso_extended_states" valueReference="0" causality="parameter" variability="fixed" initial="exact" description="Number of extended states of the ESO (the paper&apos;s 6: an 8th-order ESO)">
      <Integer start="6" min="1" max="14"/>
    </ScalarVariable>
    <!-- index 54 -->
    <ScalarVariable name="schedule_segments" valueReference="1" causality="parameter" variability="fixed" initial="exact" description="Number of schedule segments in use (0..=8)">
      <Integer start="3" min="0" max="8"/>
    </ScalarVariable>
    <!-- index 55 -->
    <ScalarVariable name="discretisation" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="Discretisation of the observers: 0 = forward Euler, ERRATA.md&apos;s reading (the default); 1 = exact zero-order hold of the linear observers (not the paper&apos;s)">
      <Integer start="0" min="0" max="1"/>
    </ScalarVariable>
    <!-- index 56 -->
    <ScalarVariable name="variant" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="Controller variant: 0 = paper, the paper&apos;s cascade-ESO ADRC (the default); 1 = preview, the stable inversion of the model along the schedule tracked by a TV-LQR, after a probe that finds joint-2 viscous friction (docs/FRICTION.md; not the paper&apos;s); 2 = replanning, the preview family for joint-2 friction it is not told: a probe tells viscous from Coulomb friction, then the preview&apos;s tracker for b̂, or the plan through stick and slip for ĉ and a replan after every slip; needs torque_limit (docs/FRICTION.md; not the paper&apos;s)">
      <Integer start="0" min="0" max="2"/>
    </ScalarVariable>
    <!-- index 57 -->
    <ScalarVariable name="external_reference" valueReference="0" causality="parameter" variability="fixed" initial="exact" description="Take f* and its second derivative from the inputs instead of the schedule">
      <Boolean start="false"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="1 2 3 4"/>
      <Unknown index="6" dependencies="1 2"/>
      <Unknown index="7" dependencies="3"/>
      <Unknown index="8" dependencies="1 2 3"/>
      <Unknown index="9" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
