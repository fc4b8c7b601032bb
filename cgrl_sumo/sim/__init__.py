"""The simulator layer: scenarios, the net, demand, vehicle states, the ego's speed
controller, and the SUMO and highway-env backends. Imports nothing above it."""
