# `make demo`: the whole suite in one process, Traj II (R = 0.15 m, gamma = 45 deg) at 1 kHz on
# the simulated motors, loaded after config/wrist.yaml. Run time: the approach move from the
# zero pose (~0.5 s), the jerk-limited speed ramp, two revolutions at 1 m/s (2 x 0.94 s), the
# ramp down, and a short hold; `duration` bounds it so the demo exits by itself.
# Sections keyed `/**/NODE` apply to NODE in any namespace (`-r __ns:=/left`); a bare `NODE:`
# key would name /NODE only.
/**/wrist_bringup:
  ros__parameters:
    duration: 3.5
    record: true
/**/trajectory_node:
  ros__parameters:
    trajectory: two
    radius: 0.15
    gamma: 0.7853981633974483
    speed: 1.0
    revolutions: 2.0
    rate: 1000.0
    autostart: true
    # ik_node, the bringup's summary and the recorder: the recording starts with the first
    # set-point (without it the recorder's discovery missed the first ~0.13 s).
    start_subscribers: 3
/**/motor_node:
  ros__parameters:
    rate: 1000.0
    internal_rate: 1000.0
    integrator: rk2
    feed_forward: true
