<?xml version="1.0" encoding="UTF-8"?>
<!-- The mixed tasks' net (intersection-mixed.net.xml): the bundled junction with a sidewalk on
     every arm edge (netconvert guesses them) and a zebra crossing over each of its four arms,
     on which vehicles must let persons cross. cgrl-sumo build-net with its mixed flag regenerates it. -->
<connections>
    <crossing node="C" edges="n_in n_out" priority="true"/>
    <crossing node="C" edges="e_in e_out" priority="true"/>
    <crossing node="C" edges="s_in s_out" priority="true"/>
    <crossing node="C" edges="w_in w_out" priority="true"/>
</connections>
