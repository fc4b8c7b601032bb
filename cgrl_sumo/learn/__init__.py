"""The learning layer: dense graph layers, the causal module, the Q-network, the DQN
learner, presets, run folders, training and evaluation. Imports sim and mdp."""
