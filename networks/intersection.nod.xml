<?xml version="1.0" encoding="UTF-8"?>
<!-- Four-way unsignalized intersection (docs/environment.md). Origin at the junction centre,
     x east, y north. The outer nodes sit 30 m beyond the junction boundary so that each
     arm's drivable edge is 30 m long; `cgrl-sumo build-net` regenerates the .net.xml. -->
<nodes>
    <node id="C" x="0.0" y="0.0" type="priority"/>
    <node id="N" x="0.0" y="38.0" type="dead_end"/>
    <node id="S" x="0.0" y="-38.0" type="dead_end"/>
    <node id="E" x="38.0" y="0.0" type="dead_end"/>
    <node id="W" x="-38.0" y="0.0" type="dead_end"/>
</nodes>
