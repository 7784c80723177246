<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="PlanarTwoLink"
  guid="{6d1c96be-5df8-42be-a422-8aa508710ce4}"
  description="Planar (horizontal) two-link arm, Pendubot / Acrobot / fully actuated (Zeng et al., Actuators 2025; ptlum NOTES section 1)"
  author="ptlum"
  version="0.1.0"
  generationTool="ptlum fmu/build.py (hand-written C99)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <ModelExchange
    modelIdentifier="PlanarTwoLink"
    completedIntegratorStepNotNeeded="true"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="model.c"/>
      <File name="fmu_common.c"/>
      <File name="fmi2.c"/>
    </SourceFiles>
  </ModelExchange>

  <CoSimulation
    modelIdentifier="PlanarTwoLink"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false">
    <SourceFiles>
      <File name="model.c"/>
      <File name="fmu_common.c"/>
      <File name="fmi2.c"/>
    </SourceFiles>
  </CoSimulation>

  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="rad/s2"><BaseUnit rad="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Transitions of the FMI state machine"/>
    <Category name="logStatusError" description="Calls that return fmi2Error"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.001"/>

  <ModelVariables>
    <!-- 1 --> <ScalarVariable name="q1" valueReference="1" causality="output" variability="continuous" initial="exact" description="Angle of joint 1 (start value: initial state)">
      <Real unit="rad" start="2.8"/>
    </ScalarVariable>
    <!-- 2 --> <ScalarVariable name="q2" valueReference="2" causality="output" variability="continuous" initial="exact" description="Angle of joint 2, relative to link 1 (start value: initial state)">
      <Real unit="rad" start="1.9"/>
    </ScalarVariable>
    <!-- 3 --> <ScalarVariable name="dq1" valueReference="3" causality="output" variability="continuous" initial="exact" description="Velocity of joint 1 (start value: initial state)">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 4 --> <ScalarVariable name="dq2" valueReference="4" causality="output" variability="continuous" initial="exact" description="Velocity of joint 2 (start value: initial state)">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- 5 --> <ScalarVariable name="der(q1)" valueReference="5" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s" derivative="1"/>
    </ScalarVariable>
    <!-- 6 --> <ScalarVariable name="der(q2)" valueReference="6" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s" derivative="2"/>
    </ScalarVariable>
    <!-- 7 --> <ScalarVariable name="der(dq1)" valueReference="7" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s2" derivative="3"/>
    </ScalarVariable>
    <!-- 8 --> <ScalarVariable name="der(dq2)" valueReference="8" causality="local" variability="continuous" initial="calculated">
      <Real unit="rad/s2" derivative="4"/>
    </ScalarVariable>
    <!-- 9 --> <ScalarVariable name="tau1" valueReference="9" causality="input" variability="continuous" description="Commanded torque at joint 1 (ignored when joint 1 is passive)">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- 10 --> <ScalarVariable name="tau2" valueReference="10" causality="input" variability="continuous" description="Commanded torque at joint 2 (ignored when joint 2 is passive)">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- 11 --> <ScalarVariable name="tau1_dist" valueReference="11" causality="input" variability="continuous" description="External disturbance torque at joint 1 (acts even when joint 1 is passive)">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- 12 --> <ScalarVariable name="tau2_dist" valueReference="12" causality="input" variability="continuous" description="External disturbance torque at joint 2 (acts even when joint 2 is passive)">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- 13 --> <ScalarVariable name="m1" valueReference="13" causality="parameter" variability="fixed" initial="exact" description="Mass of link 1">
      <Real unit="kg" min="0" start="0.2"/>
    </ScalarVariable>
    <!-- 14 --> <ScalarVariable name="m2" valueReference="14" causality="parameter" variability="fixed" initial="exact" description="Mass of link 2">
      <Real unit="kg" min="0" start="0.5"/>
    </ScalarVariable>
    <!-- 15 --> <ScalarVariable name="L1" valueReference="15" causality="parameter" variability="fixed" initial="exact" description="Length of link 1 (centre of mass at L1/2)">
      <Real unit="m" min="0" start="0.5"/>
    </ScalarVariable>
    <!-- 16 --> <ScalarVariable name="L2" valueReference="16" causality="parameter" variability="fixed" initial="exact" description="Length of link 2 (centre of mass at L2/2)">
      <Real unit="m" min="0" start="0.8"/>
    </ScalarVariable>
    <!-- 17 --> <ScalarVariable name="J1" valueReference="17" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia of link 1 about its centre of mass">
      <Real unit="kg.m2" min="0" start="0.0042"/>
    </ScalarVariable>
    <!-- 18 --> <ScalarVariable name="J2" valueReference="18" causality="parameter" variability="fixed" initial="exact" description="Moment of inertia of link 2 about its centre of mass">
      <Real unit="kg.m2" min="0" start="0.0267"/>
    </ScalarVariable>
    <!-- 19 --> <ScalarVariable name="max_step" valueReference="19" causality="parameter" variability="fixed" initial="exact" description="Largest RK4 substep of the Co-Simulation solver (each communication step takes ceil(h / max_step) equal substeps)">
      <Real unit="s" min="0" start="0.001"/>
    </ScalarVariable>
    <!-- 20 --> <ScalarVariable name="passive_joint" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="Passive joint: 1 Acrobot, 2 Pendubot, 0 fully actuated; its commanded torque is ignored">
      <Integer min="0" max="2" start="2"/>
    </ScalarVariable>
    <!-- 21 --> <ScalarVariable name="b1" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="Viscous friction of joint 1: torque -b1 dq1">
      <Real unit="N.m.s/rad" min="0" start="0"/>
    </ScalarVariable>
    <!-- 22 --> <ScalarVariable name="b2" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="Viscous friction of joint 2: torque -b2 dq2">
      <Real unit="N.m.s/rad" min="0" start="0"/>
    </ScalarVariable>
    <!-- 23 --> <ScalarVariable name="cf1" valueReference="23" causality="parameter" variability="fixed" initial="exact" description="Coulomb friction of joint 1: torque -cf1 tanh(dq1 / 0.01 rad/s)">
      <Real unit="N.m" min="0" start="0"/>
    </ScalarVariable>
    <!-- 24 --> <ScalarVariable name="cf2" valueReference="24" causality="parameter" variability="fixed" initial="exact" description="Coulomb friction of joint 2: torque -cf2 tanh(dq2 / 0.01 rad/s)">
      <Real unit="N.m" min="0" start="0"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies="1"/>
      <Unknown index="2" dependencies="2"/>
      <Unknown index="3" dependencies="3"/>
      <Unknown index="4" dependencies="4"/>
    </Outputs>
    <Derivatives>
      <Unknown index="5" dependencies="3"/>
      <Unknown index="6" dependencies="4"/>
      <Unknown index="7" dependencies="2 3 4 9 10 11 12"/>
      <Unknown index="8" dependencies="2 3 4 9 10 11 12"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
