<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="cball"
  guid="{3b1f9a52-6a0e-4c53-9d7e-0ba11f0002a0}"
  description="a bouncing ball that ends the simulation when it comes to rest; Enumeration and String ports (C test FMU of valvesim)"
  generationTool="hand-written" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="cball" canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"/>
  <UnitDefinitions>
    <Unit name="m"/><Unit name="m/s"/><Unit name="m/s2"/><Unit name="s"/>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Surface" description="what the ball bounces on">
      <Enumeration>
        <Item name="concrete" value="1" description="restitution 0.8"/>
        <Item name="rubber" value="2" description="restitution 0.9"/>
        <Item name="sand" value="3" description="restitution 0.3"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="Phase" description="what the ball is doing">
      <Enumeration>
        <Item name="falling" value="1"/>
        <Item name="rising" value="2"/>
        <Item name="resting" value="3"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors"/>
    <Category name="logStatusDiscard" description="a step that stopped short"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="5.0" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="h" valueReference="0" causality="output" variability="continuous" initial="exact" description="height above the surface"><Real start="1.0" unit="m"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="v" valueReference="1" causality="output" variability="continuous" initial="exact" description="upward velocity"><Real start="0.0" unit="m/s"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="g" valueReference="2" causality="parameter" variability="fixed" initial="exact" description="gravity"><Real start="9.81" unit="m/s2" min="0.001"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="v_rest" valueReference="3" causality="parameter" variability="fixed" initial="exact" description="a bounce slower than this leaves the ball resting"><Real start="0.1" unit="m/s" min="0.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="discard_time" valueReference="4" causality="parameter" variability="fixed" initial="exact" description="from this time on a step stops there and discards (negative: never)"><Real start="-1.0" unit="s"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="bounces" valueReference="0" causality="output" variability="discrete" initial="calculated" description="bounces so far"><Integer/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="surface" valueReference="1" causality="input" variability="discrete" description="the surface the ball bounces on"><Enumeration declaredType="Surface" start="1"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="phase" valueReference="2" causality="output" variability="discrete" initial="calculated" description="falling, rising or resting"><Enumeration declaredType="Phase"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="leader_phase" valueReference="3" causality="input" variability="discrete" description="another ball's phase"><Enumeration declaredType="Phase" start="1"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="leader_phase_seen" valueReference="4" causality="output" variability="discrete" initial="calculated" description="leader_phase, passed on"><Enumeration declaredType="Phase"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="end_at_rest" valueReference="0" causality="parameter" variability="fixed" initial="exact" description="the ball at rest ends the simulation"><Boolean start="true"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="resting" valueReference="1" causality="output" variability="discrete" initial="calculated" description="the ball lies on the surface"><Boolean/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="label" valueReference="0" causality="parameter" variability="fixed" initial="exact" description="the ball's name, in phase_name"><String start="ball"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="leader" valueReference="1" causality="input" variability="discrete" description="another ball's phase_name"><String start=""/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="leader_seen" valueReference="2" causality="output" variability="discrete" initial="calculated" description="leader, passed on"><String/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="phase_name" valueReference="3" causality="output" variability="discrete" initial="calculated" description="LABEL: falling, rising or resting"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="10" dependencies="9" dependenciesKind="dependent"/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="15" dependencies="14" dependenciesKind="dependent"/>
      <Unknown index="16" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="6" dependencies=""/>
      <Unknown index="8" dependencies="2"/>
      <Unknown index="10" dependencies="9"/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="15" dependencies="14"/>
      <Unknown index="16" dependencies="2 13"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
