"""Neural network parts: dense graph layers and the Q-network."""
