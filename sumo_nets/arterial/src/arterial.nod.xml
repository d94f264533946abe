<!-- A two-junction arterial: a signalised junction J1 and a priority junction J2 (side
     streets yield to the arterial), 250 m apart. Build: see ../README.md. -->
<nodes>
  <node id="W"  x="-250" y="0"    type="priority"/>
  <node id="J1" x="0"    y="0"    type="traffic_light"/>
  <node id="J2" x="250"  y="0"    type="priority"/>
  <node id="E"  x="500"  y="0"    type="priority"/>
  <node id="N1" x="0"    y="200"  type="priority"/>
  <node id="S1" x="0"    y="-200" type="priority"/>
  <node id="N2" x="250"  y="200"  type="priority"/>
  <node id="S2" x="250"  y="-200" type="priority"/>
</nodes>
