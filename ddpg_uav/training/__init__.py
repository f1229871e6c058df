"""Training: Table 1's loop, its state and checkpoints, the stop and best.pt rules, the run dir, resume."""
