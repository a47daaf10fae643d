"""Human demonstrations to robot trajectories."""
