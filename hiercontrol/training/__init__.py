"""Training: rsl-rl vectorized environment, rewards (eq. 4), curriculum (eq. 5, 6), entry point."""
