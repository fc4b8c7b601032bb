<?xml version="1.0" encoding="UTF-8"?>
<!-- The straight task among every road user of a real junction (docs/studies/mixed.md): the bundled
     junction with a sidewalk on every arm and a zebra crossing over each arm, pedestrians on all
     four crossings, cyclists sharing the car lanes, and a vehicle mix of cars, vans, trucks, buses
     and motorcycles with a spread of desired speeds. Every attribute is a field of the config
     dataclass of the same element name (cgrl_sumo/config/scenario.py, road_users.py). -->
<scenario task="straight-mixed">
    <net file="../networks/intersection-mixed.net.xml"/>
    <env step_length="0.1" decision_interval="1.0" duration="13.0" warmup="3.0"
         x_range="-100 100" y_range="-100 100" v_range="-20 20"/>
    <ego origin="s_in" destination="n_out" depart_pos="5.0" depart_speed="9.0" arrival_pos="25.0"
         target_speeds="0 4.5 9" speed_time_constant="0.6" max_accel="6.0" max_decel="9.0"
         length="5.0" width="2.0" clearance="20.0"/>
    <traffic hv_count="15" demand="flow" main_rate="0.1" minor_rate="0.05" arm_rates="s_in=0" brake_in_junction="false"
             accel="6.0" decel="5.0" tau="1.5" min_gap="5.0" delta="4.0" desired_speed="8.0" speed_dev="0.1"
             length="5.0" width="2.0" mix="passenger=0.75 delivery=0.1 truck=0.05 bus=0.03 motorcycle=0.07"/>
    <pedestrians rate="0.05" crossings="all" speed="1.39" speed_dev="0.1" approach="8.0" max_count="30"/>
    <cyclists rate="0.03" arm_rates="s_in=0" speed="5.56" speed_dev="0.1" max_count="10"/>
    <reward collision_reward="-2.0" speed_range="7 9" speed_reward_range="0 1" arrived_reward="1.0"
            w_collision="1.0" w_high_speed="1.0" w_task="1.0" w_on_road="1.0"/>
    <graph rows="16" dx="10.0" dy="30.0" frame="ego" map_features="true" accelerations="true" road_users="true"/>
</scenario>
