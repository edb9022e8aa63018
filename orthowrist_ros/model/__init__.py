"""Wrist physics, free of ROS: kinematics, dynamics, trajectories, actuators, parameters."""
