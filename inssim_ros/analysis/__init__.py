"""Analyses of simulated data (numpy only; no ROS)."""
