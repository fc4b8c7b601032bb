<?xml version="1.0" encoding="UTF-8"?>
<!-- East-west is the priority main road; north-south is the minor road that must yield. -->
<types>
    <type id="main" priority="2" numLanes="1" speed="10.0" width="4.0"/>
    <type id="minor" priority="1" numLanes="1" speed="10.0" width="4.0"/>
</types>
