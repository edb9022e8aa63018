# A plant that is not the model (docs/model.md, "The plant"): motor_node simulates this wrist
# while the feed-forward and the drive's friction compensation keep config/wrist.yaml's values.
# Read after config/wrist.yaml and config/demo.yaml:
#   wrist_bringup --ros-args --params-file config/wrist.yaml --params-file config/demo.yaml \
#       --params-file config/mismatch.yaml
# Inertias +-30 % body by body (masses +-10 %), a 0.5 kg payload 0.1 m along the tool, the gear
# friction twice the compensation's, 2^17 encoder counts per motor revolution through the
# gear, the drive's rate estimate, and effort noise of 0.3 % of the 23 N m continuous rating.
/**/motor_node:
  ros__parameters:
    plant:
      mass_scale: [1.1, 0.9, 1.1, 0.9]
      inertia_scale: [1.3, 0.7, 1.3, 0.7]
      actuator_inertia_scale: 1.0
      payload:
        mass: 0.5
        distance: 0.1
      own_friction: true
      friction:
        viscous: 0.1
        coulomb: 0.6
      encoder_counts: 131072
      velocity_estimate: true
      velocity_filter: 0.0005
      effort_noise: 0.07
      noise_seed: 1
