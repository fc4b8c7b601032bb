"""The MDP layer: the gymnasium env, the observation graph, the reward, scripted and
reference policies, the episode loop, frames. Imports the simulator layer only."""
