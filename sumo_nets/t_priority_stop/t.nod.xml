<nodes>
  <node id="C" x="0" y="0" type="priority_stop"/>
  <node id="W" x="-200" y="0" type="priority"/>
  <node id="E" x="200" y="0" type="priority"/>
  <node id="S" x="0" y="-200" type="priority"/>
</nodes>
