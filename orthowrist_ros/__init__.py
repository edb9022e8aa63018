"""orthowrist_ros: ROS 2 control suite for the Orthoglide 5-axis spherical parallel wrist.

Layout: `model/` is the physics (numpy only, no ROS), `nodes/` the thin ROS 2 wrappers,
`bag/` MCAP recording in the rosbag2 layout (knows no node), `analysis/` reports from bags,
`cli/` the `orthowrist` command.
"""
