<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="IndependentQuarterCar"
    instantiationToken="{8c4e810f-3df3-4a00-8276-176fa3c9f003}"
    description="Quarter car, RK4, FMI start-of-step inputs (tests/fmu-c/quarter_car.c)"
    generationTool="hand-written C" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="IndependentQuarterCar" canGetAndSetFMUState="true"
      canHandleVariableCommunicationStepSize="true" canBeInstantiatedOnlyOncePerProcess="true"/>
  <LogCategories>
    <Category name="logEvents"/>
    <Category name="logStatusError"/>
  </LogCategories>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="m_body" valueReference="1" causality="parameter" variability="fixed" start="1000" unit="kg"/>
    <Float64 name="m_wheel" valueReference="2" causality="parameter" variability="fixed" start="100" unit="kg"/>
    <Float64 name="k_susp" valueReference="3" causality="parameter" variability="fixed" start="1e5" unit="N/m"/>
    <Float64 name="c_susp" valueReference="4" causality="parameter" variability="fixed" start="1e3" unit="N.s/m"/>
    <Float64 name="k_tyre" valueReference="5" causality="parameter" variability="fixed" start="1e6" unit="N/m"/>
    <Float64 name="c_tyre" valueReference="6" causality="parameter" variability="fixed" start="0" unit="N.s/m"/>
    <Float64 name="g" valueReference="7" causality="parameter" variability="fixed" start="9.81" unit="m/s2"/>
    <Float64 name="road.z" valueReference="10" causality="input" variability="continuous" start="0" unit="m"/>
    <Float64 name="road.dz" valueReference="11" causality="input" variability="continuous" start="0" unit="m/s"/>
    <Float64 name="tyre.Fz" valueReference="20" causality="output" variability="continuous" unit="N"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="20"/>
  </ModelStructure>
</fmiModelDescription>
