<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T05:15:29.100911+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="intersection.nod.xml"/>
        <edge-files value="intersection.edg.xml"/>
        <type-files value="intersection.typ.xml"/>
    </input>

    <output>
        <output-file value="/work/main/networks/intersection.net.xml"/>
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

    <location netOffset="0.00,0.00" convBoundary="-38.00,-38.00,38.00,38.00" origBoundary="-38.00,-38.00,38.00,38.00" projParameter="!"/>

    <type id="main" priority="2" numLanes="1" speed="10.00" width="4.00"/>
    <type id="minor" priority="1" numLanes="1" speed="10.00" width="4.00"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" speed="6.79" length="9.68" width="4.00" shape="-2.00,8.00 -2.37,5.37 -3.50,3.50 -5.37,2.37 -8.00,2.00"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" speed="10.00" length="16.00" width="4.00" shape="-2.00,8.00 -2.00,-8.00"/>
    </edge>
    <edge id=":C_2" function="internal">
        <lane id=":C_2_0" index="0" speed="8.35" length="15.27" width="4.00" shape="-2.00,8.00 -1.10,4.45 1.23,1.23 4.45,-1.10 8.00,-2.00"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" speed="6.79" length="9.68" width="4.00" shape="8.00,2.00 5.37,2.37 3.50,3.50 2.37,5.37 2.00,8.00"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" speed="10.00" length="16.00" width="4.00" shape="8.00,2.00 -8.00,2.00"/>
    </edge>
    <edge id=":C_5" function="internal">
        <lane id=":C_5_0" index="0" speed="8.35" length="5.23" width="4.00" shape="8.00,2.00 4.45,1.10 3.18,0.18"/>
    </edge>
    <edge id=":C_12" function="internal">
        <lane id=":C_12_0" index="0" speed="8.35" length="10.05" width="4.00" shape="3.18,0.18 1.23,-1.23 -1.10,-4.45 -2.00,-8.00"/>
    </edge>
    <edge id=":C_6" function="internal">
        <lane id=":C_6_0" index="0" speed="6.79" length="9.68" width="4.00" shape="2.00,-8.00 2.37,-5.37 3.50,-3.50 5.37,-2.37 8.00,-2.00"/>
    </edge>
    <edge id=":C_7" function="internal">
        <lane id=":C_7_0" index="0" speed="10.00" length="16.00" width="4.00" shape="2.00,-8.00 2.00,8.00"/>
    </edge>
    <edge id=":C_8" function="internal">
        <lane id=":C_8_0" index="0" speed="8.35" length="15.27" width="4.00" shape="2.00,-8.00 1.10,-4.45 -1.23,-1.23 -4.45,1.10 -8.00,2.00"/>
    </edge>
    <edge id=":C_9" function="internal">
        <lane id=":C_9_0" index="0" speed="6.79" length="9.68" width="4.00" shape="-8.00,-2.00 -5.37,-2.37 -3.50,-3.50 -2.37,-5.37 -2.00,-8.00"/>
    </edge>
    <edge id=":C_10" function="internal">
        <lane id=":C_10_0" index="0" speed="10.00" length="16.00" width="4.00" shape="-8.00,-2.00 8.00,-2.00"/>
    </edge>
    <edge id=":C_11" function="internal">
        <lane id=":C_11_0" index="0" speed="8.35" length="5.23" width="4.00" shape="-8.00,-2.00 -4.45,-1.10 -3.18,-0.18"/>
    </edge>
    <edge id=":C_13" function="internal">
        <lane id=":C_13_0" index="0" speed="8.35" length="10.05" width="4.00" shape="-3.18,-0.18 -1.23,1.23 1.10,4.45 2.00,8.00"/>
    </edge>

    <edge id="e_in" from="E" to="C" priority="2" type="main">
        <lane id="e_in_0" index="0" speed="10.00" length="30.00" width="4.00" shape="38.00,2.00 8.00,2.00"/>
    </edge>
    <edge id="e_out" from="C" to="E" priority="2" type="main">
        <lane id="e_out_0" index="0" speed="10.00" length="30.00" width="4.00" shape="8.00,-2.00 38.00,-2.00"/>
    </edge>
    <edge id="n_in" from="N" to="C" priority="1" type="minor">
        <lane id="n_in_0" index="0" speed="10.00" length="30.00" width="4.00" shape="-2.00,38.00 -2.00,8.00"/>
    </edge>
    <edge id="n_out" from="C" to="N" priority="1" type="minor">
        <lane id="n_out_0" index="0" speed="10.00" length="30.00" width="4.00" shape="2.00,8.00 2.00,38.00"/>
    </edge>
    <edge id="s_in" from="S" to="C" priority="1" type="minor">
        <lane id="s_in_0" index="0" speed="10.00" length="30.00" width="4.00" shape="2.00,-38.00 2.00,-8.00"/>
    </edge>
    <edge id="s_out" from="C" to="S" priority="1" type="minor">
        <lane id="s_out_0" index="0" speed="10.00" length="30.00" width="4.00" shape="-2.00,-8.00 -2.00,-38.00"/>
    </edge>
    <edge id="w_in" from="W" to="C" priority="2" type="main">
        <lane id="w_in_0" index="0" speed="10.00" length="30.00" width="4.00" shape="-38.00,-2.00 -8.00,-2.00"/>
    </edge>
    <edge id="w_out" from="C" to="W" priority="2" type="main">
        <lane id="w_out_0" index="0" speed="10.00" length="30.00" width="4.00" shape="-8.00,2.00 -38.00,2.00"/>
    </edge>

    <junction id="C" type="priority" x="0.00" y="0.00" incLanes="n_in_0 e_in_0 s_in_0 w_in_0" intLanes=":C_0_0 :C_1_0 :C_2_0 :C_3_0 :C_4_0 :C_12_0 :C_6_0 :C_7_0 :C_8_0 :C_9_0 :C_10_0 :C_13_0" shape="-4.00,8.00 4.00,8.00 4.44,5.78 5.00,5.00 5.78,4.44 6.78,4.11 8.00,4.00 8.00,-4.00 5.78,-4.44 5.00,-5.00 4.44,-5.78 4.11,-6.78 4.00,-8.00 -4.00,-8.00 -4.44,-5.78 -5.00,-5.00 -5.78,-4.44 -6.78,-4.11 -8.00,-4.00 -8.00,4.00 -5.78,4.44 -5.00,5.00 -4.44,5.78 -4.11,6.78">
        <request index="0"  response="000000010000" foes="000100010000" cont="0"/>
        <request index="1"  response="111000110000" foes="111100110000" cont="0"/>
        <request index="2"  response="110011110000" foes="110011110000" cont="0"/>
        <request index="3"  response="000000000000" foes="100010000000" cont="0"/>
        <request index="4"  response="000000000000" foes="100110000111" cont="0"/>
        <request index="5"  response="011000000000" foes="011110000110" cont="1"/>
        <request index="6"  response="010000000000" foes="010000000100" cont="0"/>
        <request index="7"  response="110000111000" foes="110000111100" cont="0"/>
        <request index="8"  response="110000110011" foes="110000110011" cont="0"/>
        <request index="9"  response="000000000000" foes="000000100010" cont="0"/>
        <request index="10" response="000000000000" foes="000111100110" cont="0"/>
        <request index="11" response="000000011000" foes="000110011110" cont="1"/>
    </junction>
    <junction id="E" type="dead_end" x="38.00" y="0.00" incLanes="e_out_0" intLanes="" shape="38.00,0.00 38.00,-4.00 38.00,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="38.00" incLanes="n_out_0" intLanes="" shape="0.00,38.00 4.00,38.00 0.00,38.00"/>
    <junction id="S" type="dead_end" x="0.00" y="-38.00" incLanes="s_out_0" intLanes="" shape="0.00,-38.00 -4.00,-38.00 0.00,-38.00"/>
    <junction id="W" type="dead_end" x="-38.00" y="0.00" incLanes="w_out_0" intLanes="" shape="-38.00,0.00 -38.00,4.00 -38.00,0.00"/>

    <junction id=":C_12_0" type="internal" x="3.18" y="0.18" incLanes=":C_5_0 w_in_0" intLanes=":C_1_0 :C_2_0 :C_7_0 :C_8_0 :C_9_0 :C_10_0"/>
    <junction id=":C_13_0" type="internal" x="-3.18" y="-0.18" incLanes=":C_11_0 e_in_0" intLanes=":C_1_0 :C_2_0 :C_3_0 :C_4_0 :C_7_0 :C_8_0"/>

    <connection from="e_in" to="n_out" fromLane="0" toLane="0" via=":C_3_0" dir="r" state="M"/>
    <connection from="e_in" to="w_out" fromLane="0" toLane="0" via=":C_4_0" dir="s" state="M"/>
    <connection from="e_in" to="s_out" fromLane="0" toLane="0" via=":C_5_0" dir="l" state="m"/>
    <connection from="n_in" to="w_out" fromLane="0" toLane="0" via=":C_0_0" dir="r" state="m"/>
    <connection from="n_in" to="s_out" fromLane="0" toLane="0" via=":C_1_0" dir="s" state="m"/>
    <connection from="n_in" to="e_out" fromLane="0" toLane="0" via=":C_2_0" dir="l" state="m"/>
    <connection from="s_in" to="e_out" fromLane="0" toLane="0" via=":C_6_0" dir="r" state="m"/>
    <connection from="s_in" to="n_out" fromLane="0" toLane="0" via=":C_7_0" dir="s" state="m"/>
    <connection from="s_in" to="w_out" fromLane="0" toLane="0" via=":C_8_0" dir="l" state="m"/>
    <connection from="w_in" to="s_out" fromLane="0" toLane="0" via=":C_9_0" dir="r" state="M"/>
    <connection from="w_in" to="e_out" fromLane="0" toLane="0" via=":C_10_0" dir="s" state="M"/>
    <connection from="w_in" to="n_out" fromLane="0" toLane="0" via=":C_11_0" dir="l" state="m"/>

    <connection from=":C_0" to="w_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_1" to="s_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_2" to="e_out" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_3" to="n_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_4" to="w_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_5" to="s_out" fromLane="0" toLane="0" via=":C_12_0" dir="l" state="m"/>
    <connection from=":C_12" to="s_out" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_6" to="e_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_7" to="n_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_8" to="w_out" fromLane="0" toLane="0" dir="l" state="M"/>
    <connection from=":C_9" to="s_out" fromLane="0" toLane="0" dir="r" state="M"/>
    <connection from=":C_10" to="e_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_11" to="n_out" fromLane="0" toLane="0" via=":C_13_0" dir="l" state="m"/>
    <connection from=":C_13" to="n_out" fromLane="0" toLane="0" dir="l" state="M"/>

</net>
