<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="cball3"
  instantiationToken="{9d6b1d0e-2c4f-4a7e-8f3a-0ba11f0003a0}"
  description="the bouncing ball of ball.c as an FMI 3.0 co-simulation FMU: arrays, Enumerations, Strings, termination, early return (C test FMU of valvesim)"
  generationTool="hand-written" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="cball3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="false" canSerializeFMUState="false" hasEventMode="false"
    mightReturnEarlyFromDoStep="true" canReturnEarlyAfterIntermediateUpdate="false"
    providesIntermediateUpdate="false"/>
  <UnitDefinitions>
    <Unit name="m"/><Unit name="m/s"/><Unit name="m/s2"/><Unit name="s"/>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Surface" description="what the ball bounces on">
      <Item name="concrete" value="1" description="restitution[1]"/>
      <Item name="rubber" value="2" description="restitution[2]"/>
      <Item name="sand" value="3" description="restitution[3]"/>
    </EnumerationType>
    <EnumerationType name="Phase" description="what the ball is doing">
      <Item name="falling" value="1"/>
      <Item name="rising" value="2"/>
      <Item name="resting" value="3"/>
    </EnumerationType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors"/>
    <Category name="logStatusDiscard" description="a step that stopped short"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="5.0" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="h" valueReference="1" causality="output" variability="continuous" initial="exact" start="1.0" unit="m" description="height above the surface"/>
    <Float64 name="v" valueReference="2" causality="output" variability="continuous" initial="exact" start="0.0" unit="m/s" description="upward velocity"/>
    <Float64 name="g" valueReference="3" causality="parameter" variability="fixed" start="9.81" unit="m/s2" min="0.001" description="gravity"/>
    <Float64 name="v_rest" valueReference="4" causality="parameter" variability="fixed" start="0.1" unit="m/s" min="0.0" description="a bounce slower than this leaves the ball resting"/>
    <Float64 name="discard_time" valueReference="5" causality="parameter" variability="fixed" start="-1.0" unit="s" description="from this time on a step stops there and discards (negative: never)"/>
    <Float64 name="restitution" valueReference="17" causality="parameter" variability="fixed" start="0.8 0.9 0.3" min="0.0" max="0.999" description="the restitution of concrete, rubber and sand">
      <Dimension start="3"/>
    </Float64>
    <Float64 name="hv" valueReference="18" causality="output" variability="continuous" initial="calculated" unit="m" description="h and v as one array">
      <Dimension start="2"/>
    </Float64>
    <Int32 name="bounces" valueReference="6" causality="output" variability="discrete" initial="calculated" description="bounces so far"/>
    <Enumeration name="surface" valueReference="7" declaredType="Surface" causality="input" variability="discrete" start="1" description="the surface the ball bounces on"/>
    <Enumeration name="phase" valueReference="8" declaredType="Phase" causality="output" variability="discrete" initial="calculated" description="falling, rising or resting"/>
    <Enumeration name="leader_phase" valueReference="9" declaredType="Phase" causality="input" variability="discrete" start="1" description="another ball's phase"/>
    <Enumeration name="leader_phase_seen" valueReference="10" declaredType="Phase" causality="output" variability="discrete" initial="calculated" description="leader_phase, passed on"/>
    <Boolean name="end_at_rest" valueReference="11" causality="parameter" variability="fixed" start="true" description="the ball at rest ends the simulation"/>
    <Boolean name="resting" valueReference="12" causality="output" variability="discrete" initial="calculated" description="the ball lies on the surface"/>
    <Boolean name="early_return_at_bounce" valueReference="19" causality="parameter" variability="fixed" start="false" description="return early from doStep at every bounce"/>
    <String name="label" valueReference="13" causality="parameter" variability="fixed" description="the ball's name, in phase_name"><Start value="ball"/></String>
    <String name="leader" valueReference="14" causality="input" variability="discrete" description="another ball's phase_name"><Start value=""/></String>
    <String name="leader_seen" valueReference="15" causality="output" variability="discrete" initial="calculated" description="leader, passed on"/>
    <String name="phase_name" valueReference="16" causality="output" variability="discrete" initial="calculated" description="LABEL: falling, rising or resting"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="18" dependencies=""/>
    <Output valueReference="6" dependencies=""/>
    <Output valueReference="8" dependencies=""/>
    <Output valueReference="10" dependencies="9" dependenciesKind="dependent"/>
    <Output valueReference="12" dependencies=""/>
    <Output valueReference="15" dependencies="14" dependenciesKind="dependent"/>
    <Output valueReference="16" dependencies=""/>
    <InitialUnknown valueReference="18" dependencies="1 2"/>
    <InitialUnknown valueReference="6" dependencies=""/>
    <InitialUnknown valueReference="8" dependencies="2"/>
    <InitialUnknown valueReference="10" dependencies="9"/>
    <InitialUnknown valueReference="12" dependencies=""/>
    <InitialUnknown valueReference="15" dependencies="14"/>
    <InitialUnknown valueReference="16" dependencies="2 13"/>
  </ModelStructure>
</fmiModelDescription>
