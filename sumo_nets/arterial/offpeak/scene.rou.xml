<!-- offpeak: arterial through traffic both ways, side streets crossing and turning. -->
<routes>
  <vType id="car" vClass="passenger" sigma="0.5" tau="1.0" speedDev="0.1" impatience="0.2" jmTimegapMinor="1.0"/>
  <flow id="WE" type="car" from="W_J1" to="J2_E" begin="0" end="3600" period="exp(0.07)" departSpeed="max"/>
  <flow id="EW" type="car" from="E_J2" to="J1_W" begin="0" end="3600" period="exp(0.07)" departSpeed="max"/>
  <flow id="N1S1" type="car" from="N1_J1" to="J1_S1" begin="0" end="3600" period="exp(0.025)" departSpeed="max"/>
  <flow id="S1E" type="car" from="S1_J1" to="J2_E" begin="0" end="3600" period="exp(0.025)" departSpeed="max"/>
  <flow id="N2W" type="car" from="N2_J2" to="J1_W" begin="0" end="3600" period="exp(0.025)" departSpeed="max"/>
  <flow id="S2N2" type="car" from="S2_J2" to="J2_N2" begin="0" end="3600" period="exp(0.025)" departSpeed="max"/>
  <flow id="WS2" type="car" from="W_J1" to="J2_S2" begin="0" end="3600" period="exp(0.025)" departSpeed="max"/>
  <flow id="EN1" type="car" from="E_J2" to="J1_N1" begin="0" end="3600" period="exp(0.025)" departSpeed="max"/>
</routes>
