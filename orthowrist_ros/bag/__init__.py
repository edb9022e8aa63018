"""Rosbag2-compatible MCAP writing, reading, recovery and replay helpers (no ROS nodes here)."""
