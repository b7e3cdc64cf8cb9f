<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="cmass"
  guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="mass-spring-damper coupled to a neighbour, RK4 substeps (C test FMU of valvesim)"
  generationTool="hand-written" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="cmass" canHandleVariableCommunicationStepSize="true"
    canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"/>
  <UnitDefinitions>
    <Unit name="m"/><Unit name="m/s"/><Unit name="N"/><Unit name="kg"/><Unit name="N/m"/>
    <Unit name="N s/m"/><Unit name="s"/>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="errors"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>
  <ModelVariables>
    <!-- 1 --><ScalarVariable name="x_other" valueReference="0" causality="input" variability="continuous" description="position of the coupled neighbour"><Real start="0.0" unit="m"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="f_ext" valueReference="1" causality="input" variability="continuous" description="external force on the mass"><Real start="0.0" unit="N"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="x" valueReference="2" causality="output" variability="continuous" initial="exact" description="position of the mass"><Real start="0.0" unit="m"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="v" valueReference="3" causality="output" variability="continuous" initial="exact" description="velocity of the mass"><Real start="0.0" unit="m/s"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="f_coupling" valueReference="4" causality="output" variability="continuous" initial="calculated" description="coupling spring force on the mass"><Real unit="N"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="mass" valueReference="5" causality="parameter" variability="fixed" initial="exact" description="mass"><Real start="1.0" unit="kg" min="0.001"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="stiffness" valueReference="6" causality="parameter" variability="fixed" initial="exact" description="spring to the wall"><Real start="10.0" unit="N/m"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="damping" valueReference="7" causality="parameter" variability="tunable" initial="exact" description="damper to the wall"><Real start="0.0" unit="N s/m"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="coupling" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="coupling spring"><Real start="5.0" unit="N/m"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="fault_time" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="time from which the fault is injected"><Real start="0.0" unit="s"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="fault_mode" valueReference="0" causality="parameter" variability="fixed" initial="exact" description="0 none, 1 doStep returns fmi2Error, 2 outputs NaN"><Integer start="0"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="substeps" valueReference="1" causality="parameter" variability="fixed" initial="exact" description="RK4 substeps per doStep"><Integer start="10" min="1" max="1000"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies="1" dependenciesKind="dependent"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5" dependencies="1"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
