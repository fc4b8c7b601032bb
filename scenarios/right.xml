<?xml version="1.0" encoding="UTF-8"?>
<!-- The right task of the paper (docs/environment.md): the ego enters on the south (minor) arm
     and exits on e_out among IDM human-driven vehicles (at most 15). Every attribute is a field of
     the config dataclass of the same element name in cgrl_sumo/config.py (units there). -->
<scenario task="right">
    <net file="../networks/intersection.net.xml"/>
    <env step_length="0.1" decision_interval="1.0" duration="13.0" warmup="3.0"
         x_range="-100 100" y_range="-100 100" v_range="-20 20"/>
    <ego origin="s_in" destination="e_out" depart_pos="5.0" depart_speed="9.0" arrival_pos="25.0"
         target_speeds="0 4.5 9" speed_time_constant="0.6" max_accel="6.0" max_decel="9.0"
         length="5.0" width="2.0" clearance="20.0"/>
    <!-- IDM, paper Table I: a_max 6 m/s^2, delta 4, T 1.5 s, s0 5 m, b 5 m/s^2 -->
    <!-- Demand (docs/environment.md): Poisson arrivals per arm entry, at most
         hv_count HVs in the scene; the ego's own arm carries none ahead of it, so the task is
         crossing the cross traffic, not queueing behind it. Calibrated in docs/studies/calibration;
         demand="keep" is the saturated stress setting. -->
    <traffic hv_count="15" demand="flow" main_rate="0.1" minor_rate="0.05" arm_rates="s_in=0" brake_in_junction="false" accel="6.0" decel="5.0" tau="1.5" min_gap="5.0" delta="4.0"
             desired_speed="8.0" speed_dev="0.0" length="5.0" width="2.0"/>
    <!-- Paper eq. 4-8, all weights 1 -->
    <reward collision_reward="-2.0" speed_range="7 9" speed_reward_range="0 1" arrived_reward="1.0"
            w_collision="1.0" w_high_speed="1.0" w_task="1.0" w_on_road="1.0"/>
    <graph rows="15" dx="10.0" dy="30.0" frame="ego" map_features="true" accelerations="true"/>
</scenario>
