<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-15T05:02:10.856385+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="arterial.nod.xml"/>
        <edge-files value="arterial.edg.xml"/>
    </input>

    <output>
        <output-file value="../arterial.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-250.00,-200.00,500.00,200.00" origBoundary="-250.00,-200.00,500.00,200.00" projParameter="!"/>

    <edge id=":J1_0" function="internal">
        <lane id=":J1_0_0" index="0" speed="6.51" length="9.03" shape="-1.60,7.20 -1.95,4.75 -3.00,3.00 -4.75,1.95 -7.20,1.60"/>
    </edge>
    <edge id=":J1_1" function="internal">
        <lane id=":J1_1_0" index="0" speed="8.33" length="14.40" shape="-1.60,7.20 -1.60,-7.20"/>
    </edge>
    <edge id=":J1_2" function="internal">
        <lane id=":J1_2_0" index="0" speed="8.00" length="4.07" shape="-1.60,7.20 -1.05,3.35 -0.96,3.20"/>
    </edge>
    <edge id=":J1_12" function="internal">
        <lane id=":J1_12_0" index="0" speed="8.00" length="10.13" shape="-0.96,3.20 0.60,0.60 3.35,-1.05 7.20,-1.60"/>
    </edge>
    <edge id=":J1_3" function="internal">
        <lane id=":J1_3_0" index="0" speed="6.51" length="9.03" shape="7.20,1.60 4.75,1.95 3.00,3.00 1.95,4.75 1.60,7.20"/>
    </edge>
    <edge id=":J1_4" function="internal">
        <lane id=":J1_4_0" index="0" speed="13.89" length="14.40" shape="7.20,1.60 -7.20,1.60"/>
    </edge>
    <edge id=":J1_5" function="internal">
        <lane id=":J1_5_0" index="0" speed="8.00" length="4.07" shape="7.20,1.60 3.35,1.05 3.20,0.96"/>
    </edge>
    <edge id=":J1_13" function="internal">
        <lane id=":J1_13_0" index="0" speed="8.00" length="10.13" shape="3.20,0.96 0.60,-0.60 -1.05,-3.35 -1.60,-7.20"/>
    </edge>
    <edge id=":J1_6" function="internal">
        <lane id=":J1_6_0" index="0" speed="6.51" length="9.03" shape="1.60,-7.20 1.95,-4.75 3.00,-3.00 4.75,-1.95 7.20,-1.60"/>
    </edge>
    <edge id=":J1_7" function="internal">
        <lane id=":J1_7_0" index="0" speed="8.33" length="14.40" shape="1.60,-7.20 1.60,7.20"/>
    </edge>
    <edge id=":J1_8" function="internal">
        <lane id=":J1_8_0" index="0" speed="8.00" length="4.07" shape="1.60,-7.20 1.05,-3.35 0.96,-3.20"/>
    </edge>
    <edge id=":J1_14" function="internal">
        <lane id=":J1_14_0" index="0" speed="8.00" length="10.13" shape="0.96,-3.20 -0.60,-0.60 -3.35,1.05 -7.20,1.60"/>
    </edge>
    <edge id=":J1_9" function="internal">
        <lane id=":J1_9_0" index="0" speed="6.51" length="9.03" shape="-7.20,-1.60 -4.75,-1.95 -3.00,-3.00 -1.95,-4.75 -1.60,-7.20"/>
    </edge>
    <edge id=":J1_10" function="internal">
        <lane id=":J1_10_0" index="0" speed="13.89" length="14.40" shape="-7.20,-1.60 7.20,-1.60"/>
    </edge>
    <edge id=":J1_11" function="internal">
        <lane id=":J1_11_0" index="0" speed="8.00" length="4.07" shape="-7.20,-1.60 -3.35,-1.05 -3.20,-0.96"/>
    </edge>
    <edge id=":J1_15" function="internal">
        <lane id=":J1_15_0" index="0" speed="8.00" length="10.13" shape="-3.20,-0.96 -0.60,0.60 1.05,3.35 1.60,7.20"/>
    </edge>
    <edge id=":J2_0" function="internal">
        <lane id=":J2_0_0" index="0" speed="6.51" length="9.03" shape="248.40,7.20 248.05,4.75 247.00,3.00 245.25,1.95 242.80,1.60"/>
    </edge>
    <edge id=":J2_1" function="internal">
        <lane id=":J2_1_0" index="0" speed="8.33" length="14.40" shape="248.40,7.20 248.40,-7.20"/>
    </edge>
    <edge id=":J2_2" function="internal">
        <lane id=":J2_2_0" index="0" speed="8.00" length="14.19" shape="248.40,7.20 248.95,3.35 250.60,0.60 253.35,-1.05 257.20,-1.60"/>
    </edge>
    <edge id=":J2_3" function="internal">
        <lane id=":J2_3_0" index="0" speed="6.51" length="9.03" shape="257.20,1.60 254.75,1.95 253.00,3.00 251.95,4.75 251.60,7.20"/>
    </edge>
    <edge id=":J2_4" function="internal">
        <lane id=":J2_4_0" index="0" speed="13.89" length="14.40" shape="257.20,1.60 242.80,1.60"/>
    </edge>
    <edge id=":J2_5" function="internal">
        <lane id=":J2_5_0" index="0" speed="8.00" length="4.07" shape="257.20,1.60 253.35,1.05 253.20,0.96"/>
    </edge>
    <edge id=":J2_12" function="internal">
        <lane id=":J2_12_0" index="0" speed="8.00" length="10.13" shape="253.20,0.96 250.60,-0.60 248.95,-3.35 248.40,-7.20"/>
    </edge>
    <edge id=":J2_6" function="internal">
        <lane id=":J2_6_0" index="0" speed="6.51" length="9.03" shape="251.60,-7.20 251.95,-4.75 253.00,-3.00 254.75,-1.95 257.20,-1.60"/>
    </edge>
    <edge id=":J2_7" function="internal">
        <lane id=":J2_7_0" index="0" speed="8.33" length="14.40" shape="251.60,-7.20 251.60,7.20"/>
    </edge>
    <edge id=":J2_8" function="internal">
        <lane id=":J2_8_0" index="0" speed="8.00" length="14.19" shape="251.60,-7.20 251.05,-3.35 249.40,-0.60 246.65,1.05 242.80,1.60"/>
    </edge>
    <edge id=":J2_9" function="internal">
        <lane id=":J2_9_0" index="0" speed="6.51" length="9.03" shape="242.80,-1.60 245.25,-1.95 247.00,-3.00 248.05,-4.75 248.40,-7.20"/>
    </edge>
    <edge id=":J2_10" function="internal">
        <lane id=":J2_10_0" index="0" speed="13.89" length="14.40" shape="242.80,-1.60 257.20,-1.60"/>
    </edge>
    <edge id=":J2_11" function="internal">
        <lane id=":J2_11_0" index="0" speed="8.00" length="4.07" shape="242.80,-1.60 246.65,-1.05 246.80,-0.96"/>
    </edge>
    <edge id=":J2_13" function="internal">
        <lane id=":J2_13_0" index="0" speed="8.00" length="10.13" shape="246.80,-0.96 249.40,0.60 251.05,3.35 251.60,7.20"/>
    </edge>

    <edge id="E_J2" from="E" to="J2" priority="3">
        <lane id="E_J2_0" index="0" speed="13.89" length="242.80" shape="500.00,1.60 257.20,1.60"/>
    </edge>
    <edge id="J1_J2" from="J1" to="J2" priority="3">
        <lane id="J1_J2_0" index="0" speed="13.89" length="235.60" shape="7.20,-1.60 242.80,-1.60"/>
    </edge>
    <edge id="J1_N1" from="J1" to="N1" priority="1">
        <lane id="J1_N1_0" index="0" speed="8.33" length="192.80" shape="1.60,7.20 1.60,200.00"/>
    </edge>
    <edge id="J1_S1" from="J1" to="S1" priority="1">
        <lane id="J1_S1_0" index="0" speed="8.33" length="192.80" shape="-1.60,-7.20 -1.60,-200.00"/>
    </edge>
    <edge id="J1_W" from="J1" to="W" priority="3">
        <lane id="J1_W_0" index="0" speed="13.89" length="242.80" shape="-7.20,1.60 -250.00,1.60"/>
    </edge>
    <edge id="J2_E" from="J2" to="E" priority="3">
        <lane id="J2_E_0" index="0" speed="13.89" length="242.80" shape="257.20,-1.60 500.00,-1.60"/>
    </edge>
    <edge id="J2_J1" from="J2" to="J1" priority="3">
        <lane id="J2_J1_0" index="0" speed="13.89" length="235.60" shape="242.80,1.60 7.20,1.60"/>
    </edge>
    <edge id="J2_N2" from="J2" to="N2" priority="1">
        <lane id="J2_N2_0" index="0" speed="8.33" length="192.80" shape="251.60,7.20 251.60,200.00"/>
    </edge>
    <edge id="J2_S2" from="J2" to="S2" priority="1">
        <lane id="J2_S2_0" index="0" speed="8.33" length="192.80" shape="248.40,-7.20 248.40,-200.00"/>
    </edge>
    <edge id="N1_J1" from="N1" to="J1" priority="1">
        <lane id="N1_J1_0" index="0" speed="8.33" length="192.80" shape="-1.60,200.00 -1.60,7.20"/>
    </edge>
    <edge id="N2_J2" from="N2" to="J2" priority="1">
        <lane id="N2_J2_0" index="0" speed="8.33" length="192.80" shape="248.40,200.00 248.40,7.20"/>
    </edge>
    <edge id="S1_J1" from="S1" to="J1" priority="1">
        <lane id="S1_J1_0" index="0" speed="8.33" length="192.80" shape="1.60,-200.00 1.60,-7.20"/>
    </edge>
    <edge id="S2_J2" from="S2" to="J2" priority="1">
        <lane id="S2_J2_0" index="0" speed="8.33" length="192.80" shape="251.60,-200.00 251.60,-7.20"/>
    </edge>
    <edge id="W_J1" from="W" to="J1" priority="3">
        <lane id="W_J1_0" index="0" speed="13.89" length="242.80" shape="-250.00,-1.60 -7.20,-1.60"/>
    </edge>

    <tlLogic id="J1" type="static" programID="0" offset="0">
        <phase duration="42" state="rrrGGgrrrGGg"/>
        <phase duration="3"  state="rrryyyrrryyy"/>
        <phase duration="42" state="GGgrrrGGgrrr"/>
        <phase duration="3"  state="yyyrrryyyrrr"/>
    </tlLogic>

    <junction id="E" type="dead_end" x="500.00" y="0.00" incLanes="J2_E_0" intLanes="" shape="500.00,0.00 500.00,-3.20 500.00,0.00"/>
    <junction id="J1" type="traffic_light" x="0.00" y="0.00" incLanes="N1_J1_0 J2_J1_0 S1_J1_0 W_J1_0" intLanes=":J1_0_0 :J1_1_0 :J1_12_0 :J1_3_0 :J1_4_0 :J1_13_0 :J1_6_0 :J1_7_0 :J1_14_0 :J1_9_0 :J1_10_0 :J1_15_0" shape="-3.20,7.20 3.20,7.20 3.64,4.98 4.20,4.20 4.98,3.64 5.98,3.31 7.20,3.20 7.20,-3.20 4.98,-3.64 4.20,-4.20 3.64,-4.98 3.31,-5.98 3.20,-7.20 -3.20,-7.20 -3.64,-4.98 -4.20,-4.20 -4.98,-3.64 -5.98,-3.31 -7.20,-3.20 -7.20,3.20 -4.98,3.64 -4.20,4.20 -3.64,4.98 -3.31,5.98">
        <request index="0"  response="000000010000" foes="000100010000" cont="0"/>
        <request index="1"  response="111000110000" foes="111100110000" cont="0"/>
        <request index="2"  response="110111110000" foes="110111110000" cont="1"/>
        <request index="3"  response="000000000000" foes="100010000000" cont="0"/>
        <request index="4"  response="000100000100" foes="100110000111" cont="0"/>
        <request index="5"  response="111100000100" foes="111110000110" cont="1"/>
        <request index="6"  response="010000000000" foes="010000000100" cont="0"/>
        <request index="7"  response="110000111000" foes="110000111100" cont="0"/>
        <request index="8"  response="110000110011" foes="110000110111" cont="1"/>
        <request index="9"  response="000000000000" foes="000000100010" cont="0"/>
        <request index="10" response="000100000100" foes="000111100110" cont="0"/>
        <request index="11" response="000100011100" foes="000110111110" cont="1"/>
    </junction>
    <junction id="J2" type="priority" x="250.00" y="0.00" incLanes="N2_J2_0 E_J2_0 S2_J2_0 J1_J2_0" intLanes=":J2_0_0 :J2_1_0 :J2_2_0 :J2_3_0 :J2_4_0 :J2_12_0 :J2_6_0 :J2_7_0 :J2_8_0 :J2_9_0 :J2_10_0 :J2_13_0" shape="246.80,7.20 253.20,7.20 253.64,4.98 254.20,4.20 254.98,3.64 255.98,3.31 257.20,3.20 257.20,-3.20 254.98,-3.64 254.20,-4.20 253.64,-4.98 253.31,-5.98 253.20,-7.20 246.80,-7.20 246.36,-4.98 245.80,-4.20 245.02,-3.64 244.02,-3.31 242.80,-3.20 242.80,3.20 245.02,3.64 245.80,4.20 246.36,4.98 246.69,5.98">
        <request index="0"  response="000000010000" foes="000100010000" cont="0"/>
        <request index="1"  response="111000110000" foes="111100110000" cont="0"/>
        <request index="2"  response="110111110000" foes="110111110000" cont="0"/>
        <request index="3"  response="000000000000" foes="100010000000" cont="0"/>
        <request index="4"  response="000000000000" foes="100110000111" cont="0"/>
        <request index="5"  response="111000000000" foes="111110000110" cont="1"/>
        <request index="6"  response="010000000000" foes="010000000100" cont="0"/>
        <request index="7"  response="110000111000" foes="110000111100" cont="0"/>
        <request index="8"  response="110000110011" foes="110000110111" cont="0"/>
        <request index="9"  response="000000000000" foes="000000100010" cont="0"/>
        <request index="10" response="000000000000" foes="000111100110" cont="0"/>
        <request index="11" response="000000011000" foes="000110111110" cont="1"/>
    </junction>
    <junction id="N1" type="dead_end" x="0.00" y="200.00" incLanes="J1_N1_0" intLanes="" shape="0.00,200.00 3.20,200.00 0.00,200.00"/>
    <junction id="N2" type="dead_end" x="250.00" y="200.00" incLanes="J2_N2_0" intLanes="" shape="250.00,200.00 253.20,200.00 250.00,200.00"/>
    <junction id="S1" type="dead_end" x="0.00" y="-200.00" incLanes="J1_S1_0" intLanes="" shape="0.00,-200.00 -3.20,-200.00 0.00,-200.00"/>
    <junction id="S2" type="dead_end" x="250.00" y="-200.00" incLanes="J2_S2_0" intLanes="" shape="250.00,-200.00 246.80,-200.00 250.00,-200.00"/>
    <junction id="W" type="dead_end" x="-250.00" y="0.00" incLanes="J1_W_0" intLanes="" shape="-250.00,0.00 -250.00,3.20 -250.00,0.00"/>

    <junction id=":J1_12_0" type="internal" x="-0.96" y="3.20" incLanes=":J1_2_0 S1_J1_0" intLanes=":J1_4_0 :J1_5_0 :J1_6_0 :J1_7_0 :J1_10_0 :J1_11_0"/>
    <junction id=":J1_13_0" type="internal" x="3.20" y="0.96" incLanes=":J1_5_0 W_J1_0" intLanes=":J1_1_0 :J1_2_0 :J1_7_0 :J1_8_0 :J1_9_0 :J1_10_0"/>
    <junction id=":J1_14_0" type="internal" x="0.96" y="-3.20" incLanes=":J1_8_0 N1_J1_0" intLanes=":J1_0_0 :J1_1_0 :J1_4_0 :J1_5_0 :J1_10_0 :J1_11_0"/>
    <junction id=":J1_15_0" type="internal" x="-3.20" y="-0.96" incLanes=":J1_11_0 J2_J1_0" intLanes=":J1_1_0 :J1_2_0 :J1_3_0 :J1_4_0 :J1_7_0 :J1_8_0"/>
    <junction id=":J2_12_0" type="internal" x="253.20" y="0.96" incLanes=":J2_5_0 J1_J2_0" intLanes=":J2_1_0 :J2_2_0 :J2_7_0 :J2_8_0 :J2_9_0 :J2_10_0"/>
    <junction id=":J2_13_0" type="internal" x="246.80" y="-0.96" incLanes=":J2_11_0 E_J2_0" intLanes=":J2_1_0 :J2_2_0 :J2_3_0 :J2_4_0 :J2_7_0 :J2_8_0"/>

    <connection from="E_J2" to="J2_N2" fromLane="0" toLane="0" via=":J2_3_0" dir="r" state="M"/>
    <connection from="E_J2" to="J2_J1" fromLane="0" toLane="0" via=":J2_4_0" dir="s" state="M"/>
    <connection from="E_J2" to="J2_S2" fromLane="0" toLane="0" via=":J2_5_0" dir="l" state="m"/>
    <connection from="J1_J2" to="J2_S2" fromLane="0" toLane="0" via=":J2_9_0" dir="r" state="M"/>
    <connection from="J1_J2" to="J2_E" fromLane="0" toLane="0" via=":J2_10_0" dir="s" state="M"/>
    <connection from="J1_J2" to="J2_N2" fromLane="0" toLane="0" via=":J2_11_0" dir="l" state="m"/>
    <connection from="J2_J1" to="J1_N1" fromLane="0" toLane="0" via=":J1_3_0" tl="J1" linkIndex="3" dir="r" state="O"/>
    <connection from="J2_J1" to="J1_W" fromLane="0" toLane="0" via=":J1_4_0" tl="J1" linkIndex="4" dir="s" state="O"/>
    <connection from="J2_J1" to="J1_S1" fromLane="0" toLane="0" via=":J1_5_0" tl="J1" linkIndex="5" dir="l" state="o"/>
    <connection from="N1_J1" to="J1_W" fromLane="0" toLane="0" via=":J1_0_0" tl="J1" linkIndex="0" dir="r" state="o"/>
    <connection from="N1_J1" to="J1_S1" fromLane="0" toLane="0" via=":J1_1_0" tl="J1" linkIndex="1" dir="s" state="o"/>
    <connection from="N1_J1" to="J1_J2" fromLane="0" toLane="0" via=":J1_2_0" tl="J1" linkIndex="2" dir="l" state="o"/>
    <connection from="N2_J2" to="J2_J1" fromLane="0" toLane="0" via=":J2_0_0" dir="r" state="m"/>
    <connection from="N2_J2" to="J2_S2" fromLane="0" toLane="0" via=":J2_1_0" dir="s" state="m"/>
    <connection from="N2_J2" to="J2_E" fromLane="0" toLane="0" via=":J2_2_0" dir="l" state="m"/>
    <connection from="S1_J1" to="J1_J2" fromLane="0" toLane="0" via=":J1_6_0" tl="J1" linkIndex="6" dir="r" state="o"/>
    <connection from="S1_J1" to="J1_N1" fromLane="0" toLane="0" via=":J1_7_0" tl="J1" linkIndex="7" dir="s" state="o"/>
    <connection from="S1_J1" to="J1_W" fromLane="0" toLane="0" via=":J1_8_0" tl="J1" linkIndex="8" dir="l" state="o"/>
    <connection from="S2_J2" to="J2_E" fromLane="0" toLane="0" via=":J2_6_0" dir="r" state="m"/>
    <connection from="S2_J2" to="J2_N2" fromLane="0" toLane="0" via=":J2_7_0" dir="s" state="m"/>
    <connection from="S2_J2" to="J2_J1" fromLane="0" toLane="0" via=":J2_8_0" dir="l" state="m"/>
    <connection from="W_J1" to="J1_S1" fromLane="0" toLane="0" via=":J1_9_0" tl="J1" linkIndex="9" dir="r" state="O"/>
    <connection from="W_J1" to="J1_J2" fromLane="0" toLane="0" via=":J1_10_0" tl="J1" linkIndex="10" dir="s" state="O"/>
    <connection from="W_J1" to="J1_N1" fromLane="0" toLane="0" via=":J1_11_0" tl="J1" linkIndex="11" dir="l" state="o"/>

    <connection from=":J1_0" to="J1_W" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J1_1" to="J1_S1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_2" to="J1_J2" fromLane="0" toLane="0" via=":J1_12_0" dir="l" state="m"/>
    <connection from=":J1_12" to="J1_J2" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J1_3" to="J1_N1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J1_4" to="J1_W" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_5" to="J1_S1" fromLane="0" toLane="0" via=":J1_13_0" dir="l" state="m"/>
    <connection from=":J1_13" to="J1_S1" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J1_6" to="J1_J2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J1_7" to="J1_N1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_8" to="J1_W" fromLane="0" toLane="0" via=":J1_14_0" dir="l" state="m"/>
    <connection from=":J1_14" to="J1_W" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J1_9" to="J1_S1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J1_10" to="J1_J2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J1_11" to="J1_N1" fromLane="0" toLane="0" via=":J1_15_0" dir="l" state="m"/>
    <connection from=":J1_15" to="J1_N1" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J2_0" to="J2_J1" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J2_1" to="J2_S2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_2" to="J2_E" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J2_3" to="J2_N2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J2_4" to="J2_J1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_5" to="J2_S2" fromLane="0" toLane="0" via=":J2_12_0" dir="l" state="m"/>
    <connection from=":J2_12" to="J2_S2" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J2_6" to="J2_E" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J2_7" to="J2_N2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_8" to="J2_J1" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":J2_9" to="J2_S2" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":J2_10" to="J2_E" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":J2_11" to="J2_N2" fromLane="0" toLane="0" via=":J2_13_0" dir="l" state="m"/>
    <connection from=":J2_13" to="J2_N2" fromLane="0" toLane="0" dir="l" state="M"/>

</net>
