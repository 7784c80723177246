<?xml version="1.0" encoding="UTF-8"?>
<!-- The PlanarTwoLink FMU in FMI 3.0: the variables, units, start values and value
     references of modelDescription.xml (FMI 2.0), plus the independent variable
     time (value reference 0). config.h holds the same numbers. -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="PlanarTwoLink"
  instantiationToken="{2fab323d-ce7d-4c61-9596-a196dad38778}"
  description="Planar (horizontal) two-link arm, Pendubot / Acrobot / fully actuated (Zeng et al., Actuators 2025; ptlum NOTES section 1)"
  author="ptlum"
  version="0.1.0"
  generationTool="ptlum fmu/build.py (hand-written C99)"
  variableNamingConvention="structured">

  <ModelExchange
    modelIdentifier="PlanarTwoLink"
    needsCompletedIntegratorStep="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"/>

  <CoSimulation
    modelIdentifier="PlanarTwoLink"
    canHandleVariableCommunicationStepSize="true"
    maxOutputDerivativeOrder="0"
    canReturnEarlyAfterIntermediateUpdate="false"
    hasEventMode="false"
    providesIntermediateUpdate="false"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    providesDirectionalDerivatives="false"
    providesAdjointDerivatives="false"/>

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
    <Category name="logStatusError" description="Calls that return fmi3Error"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.001"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"
      unit="s" description="Simulation time"/>
    <Float64 name="q1" valueReference="1" causality="output" variability="continuous"
      initial="exact" unit="rad" start="2.8"
      description="Angle of joint 1 (start value: initial state)"/>
    <Float64 name="q2" valueReference="2" causality="output" variability="continuous"
      initial="exact" unit="rad" start="1.9"
      description="Angle of joint 2, relative to link 1 (start value: initial state)"/>
    <Float64 name="dq1" valueReference="3" causality="output" variability="continuous"
      initial="exact" unit="rad/s" start="0"
      description="Velocity of joint 1 (start value: initial state)"/>
    <Float64 name="dq2" valueReference="4" causality="output" variability="continuous"
      initial="exact" unit="rad/s" start="0"
      description="Velocity of joint 2 (start value: initial state)"/>
    <Float64 name="der(q1)" valueReference="5" causality="local" variability="continuous"
      initial="calculated" unit="rad/s" derivative="1"/>
    <Float64 name="der(q2)" valueReference="6" causality="local" variability="continuous"
      initial="calculated" unit="rad/s" derivative="2"/>
    <Float64 name="der(dq1)" valueReference="7" causality="local" variability="continuous"
      initial="calculated" unit="rad/s2" derivative="3"/>
    <Float64 name="der(dq2)" valueReference="8" causality="local" variability="continuous"
      initial="calculated" unit="rad/s2" derivative="4"/>
    <Float64 name="tau1" valueReference="9" causality="input" variability="continuous"
      unit="N.m" start="0"
      description="Commanded torque at joint 1 (ignored when joint 1 is passive)"/>
    <Float64 name="tau2" valueReference="10" causality="input" variability="continuous"
      unit="N.m" start="0"
      description="Commanded torque at joint 2 (ignored when joint 2 is passive)"/>
    <Float64 name="tau1_dist" valueReference="11" causality="input" variability="continuous"
      unit="N.m" start="0"
      description="External disturbance torque at joint 1 (acts even when joint 1 is passive)"/>
    <Float64 name="tau2_dist" valueReference="12" causality="input" variability="continuous"
      unit="N.m" start="0"
      description="External disturbance torque at joint 2 (acts even when joint 2 is passive)"/>
    <Float64 name="m1" valueReference="13" causality="parameter" variability="fixed"
      initial="exact" unit="kg" min="0" start="0.2"
      description="Mass of link 1"/>
    <Float64 name="m2" valueReference="14" causality="parameter" variability="fixed"
      initial="exact" unit="kg" min="0" start="0.5"
      description="Mass of link 2"/>
    <Float64 name="L1" valueReference="15" causality="parameter" variability="fixed"
      initial="exact" unit="m" min="0" start="0.5"
      description="Length of link 1 (centre of mass at L1/2)"/>
    <Float64 name="L2" valueReference="16" causality="parameter" variability="fixed"
      initial="exact" unit="m" min="0" start="0.8"
      description="Length of link 2 (centre of mass at L2/2)"/>
    <Float64 name="J1" valueReference="17" causality="parameter" variability="fixed"
      initial="exact" unit="kg.m2" min="0" start="0.0042"
      description="Moment of inertia of link 1 about its centre of mass"/>
    <Float64 name="J2" valueReference="18" causality="parameter" variability="fixed"
      initial="exact" unit="kg.m2" min="0" start="0.0267"
      description="Moment of inertia of link 2 about its centre of mass"/>
    <Float64 name="max_step" valueReference="19" causality="parameter" variability="fixed"
      initial="exact" unit="s" min="0" start="0.001"
      description="Largest RK4 substep of the Co-Simulation solver (each communication step takes ceil(h / max_step) equal substeps)"/>
    <Int32 name="passive_joint" valueReference="20" causality="parameter" variability="fixed"
      initial="exact" min="0" max="2" start="2"
      description="Passive joint: 1 Acrobot, 2 Pendubot, 0 fully actuated; its commanded torque is ignored"/>
    <Float64 name="b1" valueReference="21" causality="parameter" variability="fixed"
      initial="exact" unit="N.m.s/rad" min="0" start="0"
      description="Viscous friction of joint 1: torque -b1 dq1"/>
    <Float64 name="b2" valueReference="22" causality="parameter" variability="fixed"
      initial="exact" unit="N.m.s/rad" min="0" start="0"
      description="Viscous friction of joint 2: torque -b2 dq2"/>
    <Float64 name="cf1" valueReference="23" causality="parameter" variability="fixed"
      initial="exact" unit="N.m" min="0" start="0"
      description="Coulomb friction of joint 1: torque -cf1 tanh(dq1 / 0.01 rad/s)"/>
    <Float64 name="cf2" valueReference="24" causality="parameter" variability="fixed"
      initial="exact" unit="N.m" min="0" start="0"
      description="Coulomb friction of joint 2: torque -cf2 tanh(dq2 / 0.01 rad/s)"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="1" dependencies="1"/>
    <Output valueReference="2" dependencies="2"/>
    <Output valueReference="3" dependencies="3"/>
    <Output valueReference="4" dependencies="4"/>
    <ContinuousStateDerivative valueReference="5" dependencies="3"/>
    <ContinuousStateDerivative valueReference="6" dependencies="4"/>
    <ContinuousStateDerivative valueReference="7" dependencies="2 3 4 9 10 11 12"/>
    <ContinuousStateDerivative valueReference="8" dependencies="2 3 4 9 10 11 12"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="7"/>
    <InitialUnknown valueReference="8"/>
  </ModelStructure>

</fmiModelDescription>
