<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-25T14:06:15.171784+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="intersection.nod.xml"/>
        <edge-files value="intersection.edg.xml"/>
        <connection-files value="intersection.crossings.xml"/>
        <type-files value="intersection.typ.xml"/>
    </input>

    <output>
        <output-file value="/work/main/networks/intersection-mixed.net.xml"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <junctions>
        <no-turnarounds value="true"/>
    </junctions>

    <pedestrian>
        <sidewalks.guess value="true"/>
        <sidewalks.guess.min-speed value="0"/>
    </pedestrian>

</netconvertConfiguration>
-->

<net version="1.20" junctionCornerDetail="5" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-38.00,-38.00,38.00,38.00" origBoundary="-38.00,-38.00,38.00,38.00" projParameter="!"/>

    <type id="main" priority="2" numLanes="1" speed="10.00" width="4.00"/>
    <type id="minor" priority="1" numLanes="1" speed="10.00" width="4.00"/>

    <edge id=":C_0" function="internal">
        <lane id=":C_0_0" index="0" disallow="pedestrian" speed="6.79" length="9.68" width="4.00" shape="-2.00,8.00 -2.38,5.38 -3.50,3.50 -5.38,2.38 -8.00,2.00"/>
    </edge>
    <edge id=":C_1" function="internal">
        <lane id=":C_1_0" index="0" disallow="pedestrian" speed="10.00" length="16.00" width="4.00" shape="-2.00,8.00 -2.00,-8.00"/>
    </edge>
    <edge id=":C_2" function="internal">
        <lane id=":C_2_0" index="0" disallow="pedestrian" speed="8.35" length="15.27" width="4.00" shape="-2.00,8.00 -1.10,4.45 1.23,1.23 4.45,-1.10 8.00,-2.00"/>
    </edge>
    <edge id=":C_3" function="internal">
        <lane id=":C_3_0" index="0" disallow="pedestrian" speed="6.79" length="9.68" width="4.00" shape="8.00,2.00 5.38,2.38 3.50,3.50 2.38,5.38 2.00,8.00"/>
    </edge>
    <edge id=":C_4" function="internal">
        <lane id=":C_4_0" index="0" disallow="pedestrian" speed="10.00" length="16.00" width="4.00" shape="8.00,2.00 -8.00,2.00"/>
    </edge>
    <edge id=":C_5" function="internal">
        <lane id=":C_5_0" index="0" disallow="pedestrian" speed="8.35" length="15.27" width="4.00" shape="8.00,2.00 4.45,1.10 1.23,-1.23 -1.10,-4.45 -2.00,-8.00"/>
    </edge>
    <edge id=":C_6" function="internal">
        <lane id=":C_6_0" index="0" disallow="pedestrian" speed="6.79" length="9.68" width="4.00" shape="2.00,-8.00 2.38,-5.38 3.50,-3.50 5.38,-2.38 8.00,-2.00"/>
    </edge>
    <edge id=":C_7" function="internal">
        <lane id=":C_7_0" index="0" disallow="pedestrian" speed="10.00" length="16.00" width="4.00" shape="2.00,-8.00 2.00,8.00"/>
    </edge>
    <edge id=":C_8" function="internal">
        <lane id=":C_8_0" index="0" disallow="pedestrian" speed="8.35" length="15.27" width="4.00" shape="2.00,-8.00 1.10,-4.45 -1.23,-1.23 -4.45,1.10 -8.00,2.00"/>
    </edge>
    <edge id=":C_9" function="internal">
        <lane id=":C_9_0" index="0" disallow="pedestrian" speed="6.79" length="9.68" width="4.00" shape="-8.00,-2.00 -5.38,-2.38 -3.50,-3.50 -2.38,-5.38 -2.00,-8.00"/>
    </edge>
    <edge id=":C_10" function="internal">
        <lane id=":C_10_0" index="0" disallow="pedestrian" speed="10.00" length="16.00" width="4.00" shape="-8.00,-2.00 8.00,-2.00"/>
    </edge>
    <edge id=":C_11" function="internal">
        <lane id=":C_11_0" index="0" disallow="pedestrian" speed="8.35" length="15.27" width="4.00" shape="-8.00,-2.00 -4.45,-1.10 -1.23,1.23 1.10,4.45 2.00,8.00"/>
    </edge>
    <edge id=":C_c0" function="crossing" crossingEdges="n_out n_in">
        <lane id=":C_c0_0" index="0" allow="pedestrian" speed="2.78" length="8.00" width="4.00" shape="4.00,6.00 -4.00,6.00" outlineShape="4.10,8.00 -4.10,8.00 -8.00,4.00 -8.00,6.00 -6.00,8.00 -4.00,8.00 -8.00,4.00 8.00,4.00 6.78,4.11 5.78,4.44 5.00,5.00 4.44,5.78 4.11,6.78"/>
    </edge>
    <edge id=":C_c1" function="crossing" crossingEdges="e_out e_in">
        <lane id=":C_c1_0" index="0" allow="pedestrian" speed="2.78" length="8.00" width="4.00" shape="6.00,-4.00 6.00,4.00" outlineShape="8.00,-4.10 8.00,4.10 4.00,8.00 6.00,8.00 8.00,6.00 8.00,4.00 4.00,8.00 4.00,-8.00 4.11,-6.78 4.44,-5.78 5.00,-5.00 5.78,-4.44 6.78,-4.11"/>
    </edge>
    <edge id=":C_c2" function="crossing" crossingEdges="s_out s_in">
        <lane id=":C_c2_0" index="0" allow="pedestrian" speed="2.78" length="8.00" width="4.00" shape="-4.00,-6.00 4.00,-6.00" outlineShape="-4.10,-8.00 4.10,-8.00 8.00,-4.00 8.00,-6.00 6.00,-8.00 4.00,-8.00 8.00,-4.00 -8.00,-4.00 -6.78,-4.11 -5.78,-4.44 -5.00,-5.00 -4.44,-5.78 -4.11,-6.78"/>
    </edge>
    <edge id=":C_c3" function="crossing" crossingEdges="w_out w_in">
        <lane id=":C_c3_0" index="0" allow="pedestrian" speed="2.78" length="8.00" width="4.00" shape="-6.00,4.00 -6.00,-4.00" outlineShape="-8.00,4.10 -8.00,-4.10 -4.00,-8.00 -6.00,-8.00 -8.00,-6.00 -8.00,-4.00 -4.00,-8.00 -4.00,8.00 -4.11,6.78 -4.44,5.78 -5.00,5.00 -5.78,4.44 -6.78,4.11"/>
    </edge>
    <edge id=":C_w0" function="walkingarea">
        <lane id=":C_w0_0" index="0" allow="pedestrian" speed="2.78" length="3.30" width="4.00" shape="-8.00,4.00 -8.00,6.00 -6.00,8.00 -4.00,8.00 -4.11,6.78 -4.44,5.78 -5.00,5.00 -5.78,4.44 -6.78,4.11"/>
    </edge>
    <edge id=":C_w1" function="walkingarea">
        <lane id=":C_w1_0" index="0" allow="pedestrian" speed="2.78" length="3.30" width="4.00" shape="4.00,8.00 6.00,8.00 8.00,6.00 8.00,4.00 6.78,4.11 5.78,4.44 5.00,5.00 4.44,5.78 4.11,6.78"/>
    </edge>
    <edge id=":C_w2" function="walkingarea">
        <lane id=":C_w2_0" index="0" allow="pedestrian" speed="2.78" length="3.30" width="4.00" shape="8.00,-4.00 8.00,-6.00 6.00,-8.00 4.00,-8.00 4.11,-6.78 4.44,-5.78 5.00,-5.00 5.78,-4.44 6.78,-4.11"/>
    </edge>
    <edge id=":C_w3" function="walkingarea">
        <lane id=":C_w3_0" index="0" allow="pedestrian" speed="2.78" length="3.30" width="4.00" shape="-4.00,-8.00 -6.00,-8.00 -8.00,-6.00 -8.00,-4.00 -6.78,-4.11 -5.78,-4.44 -5.00,-5.00 -4.44,-5.78 -4.11,-6.78"/>
    </edge>
    <edge id=":E_w0" function="walkingarea">
        <lane id=":E_w0_0" index="0" allow="pedestrian" speed="2.78" length="10.00" width="2.00" shape="38.00,4.00 38.00,6.00 38.00,-6.00 38.00,-4.00"/>
    </edge>
    <edge id=":N_w0" function="walkingarea">
        <lane id=":N_w0_0" index="0" allow="pedestrian" speed="2.78" length="10.00" width="2.00" shape="-4.00,38.00 -6.00,38.00 6.00,38.00 4.00,38.00"/>
    </edge>
    <edge id=":S_w0" function="walkingarea">
        <lane id=":S_w0_0" index="0" allow="pedestrian" speed="2.78" length="10.00" width="2.00" shape="4.00,-38.00 6.00,-38.00 -6.00,-38.00 -4.00,-38.00"/>
    </edge>
    <edge id=":W_w0" function="walkingarea">
        <lane id=":W_w0_0" index="0" allow="pedestrian" speed="2.78" length="10.00" width="2.00" shape="-38.00,-4.00 -38.00,-6.00 -38.00,6.00 -38.00,4.00"/>
    </edge>

    <edge id="e_in" from="E" to="C" priority="2" type="main">
        <lane id="e_in_0" index="0" allow="pedestrian" speed="10.00" length="30.00" width="2.00" shape="38.00,5.00 8.00,5.00"/>
        <lane id="e_in_1" index="1" disallow="pedestrian" speed="10.00" length="30.00" width="4.00" shape="38.00,2.00 8.00,2.00"/>
    </edge>
    <edge id="e_out" from="C" to="E" priority="2" type="main">
        <lane id="e_out_0" index="0" allow="pedestrian" speed="10.00" length="30.00" width="2.00" shape="8.00,-5.00 38.00,-5.00"/>
        <lane id="e_out_1" index="1" disallow="pedestrian" speed="10.00" length="30.00" width="4.00" shape="8.00,-2.00 38.00,-2.00"/>
    </edge>
    <edge id="n_in" from="N" to="C" priority="1" type="minor">
        <lane id="n_in_0" index="0" allow="pedestrian" speed="10.00" length="30.00" width="2.00" shape="-5.00,38.00 -5.00,8.00"/>
        <lane id="n_in_1" index="1" disallow="pedestrian" speed="10.00" length="30.00" width="4.00" shape="-2.00,38.00 -2.00,8.00"/>
    </edge>
    <edge id="n_out" from="C" to="N" priority="1" type="minor">
        <lane id="n_out_0" index="0" allow="pedestrian" speed="10.00" length="30.00" width="2.00" shape="5.00,8.00 5.00,38.00"/>
        <lane id="n_out_1" index="1" disallow="pedestrian" speed="10.00" length="30.00" width="4.00" shape="2.00,8.00 2.00,38.00"/>
    </edge>
    <edge id="s_in" from="S" to="C" priority="1" type="minor">
        <lane id="s_in_0" index="0" allow="pedestrian" speed="10.00" length="30.00" width="2.00" shape="5.00,-38.00 5.00,-8.00"/>
        <lane id="s_in_1" index="1" disallow="pedestrian" speed="10.00" length="30.00" width="4.00" shape="2.00,-38.00 2.00,-8.00"/>
    </edge>
    <edge id="s_out" from="C" to="S" priority="1" type="minor">
        <lane id="s_out_0" index="0" allow="pedestrian" speed="10.00" length="30.00" width="2.00" shape="-5.00,-8.00 -5.00,-38.00"/>
        <lane id="s_out_1" index="1" disallow="pedestrian" speed="10.00" length="30.00" width="4.00" shape="-2.00,-8.00 -2.00,-38.00"/>
    </edge>
    <edge id="w_in" from="W" to="C" priority="2" type="main">
        <lane id="w_in_0" index="0" allow="pedestrian" speed="10.00" length="30.00" width="2.00" shape="-38.00,-5.00 -8.00,-5.00"/>
        <lane id="w_in_1" index="1" disallow="pedestrian" speed="10.00" length="30.00" width="4.00" shape="-38.00,-2.00 -8.00,-2.00"/>
    </edge>
    <edge id="w_out" from="C" to="W" priority="2" type="main">
        <lane id="w_out_0" index="0" allow="pedestrian" speed="10.00" length="30.00" width="2.00" shape="-8.00,5.00 -38.00,5.00"/>
        <lane id="w_out_1" index="1" disallow="pedestrian" speed="10.00" length="30.00" width="4.00" shape="-8.00,2.00 -38.00,2.00"/>
    </edge>

    <junction id="C" type="priority" x="0.00" y="0.00" incLanes="n_in_0 n_in_1 e_in_0 e_in_1 s_in_0 s_in_1 w_in_0 w_in_1 :C_w1_0 :C_w2_0 :C_w3_0 :C_w0_0" intLanes=":C_0_0 :C_1_0 :C_2_0 :C_3_0 :C_4_0 :C_5_0 :C_6_0 :C_7_0 :C_8_0 :C_9_0 :C_10_0 :C_11_0 :C_c0_0 :C_c1_0 :C_c2_0 :C_c3_0" shape="-6.00,8.00 6.00,8.00 6.22,6.89 6.50,6.50 6.89,6.22 7.39,6.06 8.00,6.00 8.00,-6.00 6.89,-6.22 6.50,-6.50 6.22,-6.89 6.06,-7.39 6.00,-8.00 -6.00,-8.00 -6.22,-6.89 -6.50,-6.50 -6.89,-6.22 -7.39,-6.06 -8.00,-6.00 -8.00,6.00 -6.89,6.22 -6.50,6.50 -6.22,6.89 -6.06,7.39">
        <request index="0"  response="1001000000010000" foes="1001000100010000" cont="0"/>
        <request index="1"  response="0101111000110000" foes="0101111100110000" cont="0"/>
        <request index="2"  response="0011110011110000" foes="0011110011110000" cont="0"/>
        <request index="3"  response="0011000000000000" foes="0011100010000000" cont="0"/>
        <request index="4"  response="1010000000000000" foes="1010100110000111" cont="0"/>
        <request index="5"  response="0110011000000000" foes="0110011110000110" cont="0"/>
        <request index="6"  response="0110010000000000" foes="0110010000000100" cont="0"/>
        <request index="7"  response="0101110000111000" foes="0101110000111100" cont="0"/>
        <request index="8"  response="1100110000110011" foes="1100110000110011" cont="0"/>
        <request index="9"  response="1100000000000000" foes="1100000000100010" cont="0"/>
        <request index="10" response="1010000000000000" foes="1010000111100110" cont="0"/>
        <request index="11" response="1001000000011000" foes="1001000110011110" cont="0"/>
        <request index="12" response="0000000000000000" foes="0000100010001111" cont="0"/>
        <request index="13" response="0000000000000000" foes="0000010001111100" cont="0"/>
        <request index="14" response="0000000000000000" foes="0000001111100010" cont="0"/>
        <request index="15" response="0000000000000000" foes="0000111100010001" cont="0"/>
    </junction>
    <junction id="E" type="dead_end" x="38.00" y="0.00" incLanes="e_out_0 e_out_1" intLanes="" shape="38.00,0.00 38.00,-6.00 38.00,0.00"/>
    <junction id="N" type="dead_end" x="0.00" y="38.00" incLanes="n_out_0 n_out_1" intLanes="" shape="0.00,38.00 6.00,38.00 0.00,38.00"/>
    <junction id="S" type="dead_end" x="0.00" y="-38.00" incLanes="s_out_0 s_out_1" intLanes="" shape="0.00,-38.00 -6.00,-38.00 0.00,-38.00"/>
    <junction id="W" type="dead_end" x="-38.00" y="0.00" incLanes="w_out_0 w_out_1" intLanes="" shape="-38.00,0.00 -38.00,6.00 -38.00,0.00"/>

    <connection from="e_in" to="n_out" fromLane="1" toLane="1" via=":C_3_0" dir="r" state="m"/>
    <connection from="e_in" to="w_out" fromLane="1" toLane="1" via=":C_4_0" dir="s" state="m"/>
    <connection from="e_in" to="s_out" fromLane="1" toLane="1" via=":C_5_0" dir="l" state="m"/>
    <connection from="n_in" to="w_out" fromLane="1" toLane="1" via=":C_0_0" dir="r" state="m"/>
    <connection from="n_in" to="s_out" fromLane="1" toLane="1" via=":C_1_0" dir="s" state="m"/>
    <connection from="n_in" to="e_out" fromLane="1" toLane="1" via=":C_2_0" dir="l" state="m"/>
    <connection from="s_in" to="e_out" fromLane="1" toLane="1" via=":C_6_0" dir="r" state="m"/>
    <connection from="s_in" to="n_out" fromLane="1" toLane="1" via=":C_7_0" dir="s" state="m"/>
    <connection from="s_in" to="w_out" fromLane="1" toLane="1" via=":C_8_0" dir="l" state="m"/>
    <connection from="w_in" to="s_out" fromLane="1" toLane="1" via=":C_9_0" dir="r" state="m"/>
    <connection from="w_in" to="e_out" fromLane="1" toLane="1" via=":C_10_0" dir="s" state="m"/>
    <connection from="w_in" to="n_out" fromLane="1" toLane="1" via=":C_11_0" dir="l" state="m"/>

    <connection from=":C_0" to="w_out" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":C_1" to="s_out" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":C_2" to="e_out" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_3" to="n_out" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":C_4" to="w_out" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":C_5" to="s_out" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_6" to="e_out" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":C_7" to="n_out" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":C_8" to="w_out" fromLane="0" toLane="1" dir="l" state="M"/>
    <connection from=":C_9" to="s_out" fromLane="0" toLane="1" dir="r" state="M"/>
    <connection from=":C_10" to="e_out" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":C_11" to="n_out" fromLane="0" toLane="1" dir="l" state="M"/>

    <connection from=":C_c0" to=":C_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_c1" to=":C_w1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_c2" to=":C_w2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_c3" to=":C_w3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w0" to=":C_c3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w0" to="w_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="n_in" to=":C_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w1" to=":C_c0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w1" to="n_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="e_in" to=":C_w1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w2" to=":C_c1" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w2" to="e_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="s_in" to=":C_w2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w3" to=":C_c2" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":C_w3" to="s_out" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="w_in" to=":C_w3" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":E_w0" to="e_in" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="e_out" to=":E_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":N_w0" to="n_in" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="n_out" to=":N_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":S_w0" to="s_in" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="s_out" to=":S_w0" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":W_w0" to="w_in" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from="w_out" to=":W_w0" fromLane="0" toLane="0" dir="s" state="M"/>
</net>
