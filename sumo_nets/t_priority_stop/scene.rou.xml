<routes>
  <vType id="car" vClass="passenger" sigma="0.5" tau="1.0" speedDev="0.1" impatience="0.2" jmTimegapMinor="1.0"/>
  <flow id="WE" type="car" from="WC" to="CE" begin="0" end="3600" period="exp(0.08)" departSpeed="max"/>
  <flow id="EW" type="car" from="EC" to="CW" begin="0" end="3600" period="exp(0.08)" departSpeed="max"/>
  <flow id="WS" type="car" from="WC" to="CS" begin="0" end="3600" period="exp(0.03)" departSpeed="max"/>
  <flow id="ES" type="car" from="EC" to="CS" begin="0" end="3600" period="exp(0.03)" departSpeed="max"/>
  <flow id="SW" type="car" from="SC" to="CW" begin="0" end="3600" period="exp(0.04)" departSpeed="max"/>
  <flow id="SE" type="car" from="SC" to="CE" begin="0" end="3600" period="exp(0.04)" departSpeed="max"/>
</routes>
