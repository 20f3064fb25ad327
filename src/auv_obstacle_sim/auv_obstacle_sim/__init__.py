"""Obstacle world, simulated sonar, kinematic vehicle simulator and the Kalman-filtered obstacle state estimator."""
