<?xml version="1.0" encoding="UTF-8"?>
<!-- One lane per direction on each arm: <arm>_in drives towards the junction, <arm>_out away. -->
<edges>
    <edge id="s_in" from="S" to="C" type="minor"/>
    <edge id="s_out" from="C" to="S" type="minor"/>
    <edge id="n_in" from="N" to="C" type="minor"/>
    <edge id="n_out" from="C" to="N" type="minor"/>
    <edge id="e_in" from="E" to="C" type="main"/>
    <edge id="e_out" from="C" to="E" type="main"/>
    <edge id="w_in" from="W" to="C" type="main"/>
    <edge id="w_out" from="C" to="W" type="main"/>
</edges>
