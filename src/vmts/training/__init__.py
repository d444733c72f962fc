"""Training: presets, the PPO runner and checkpoints."""
