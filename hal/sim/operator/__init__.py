"""Parts of the simulated human operator: arm model, minimum-jerk motions, tracker faults."""
