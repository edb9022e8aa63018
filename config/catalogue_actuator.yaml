# Wrist parameters (docs/interface.md), SI units and radians: the catalogue-actuator reading.
# Bodies, gravity, tool and workspace: identical to config/wrist.yaml (representative defaults,
# docs/model.md: ~1 kg bodies, COM offsets 1-6 cm, inertias near 2e-3 kg m^2).
# Actuators: a catalogue actuator of the paper's class, Harmonic Drive CHA-20A-80 as reported in
# docs/model.md, "Motors" ("as reported": ratio 80, 74 N m peak, 1.48 kg m^2 reflected to
# the output); not checked against a datasheet here. inertia_at_joint = 1.48 kg m^2 is that
# output-side (reflected) inertia. For comparison: the paper's printed motor inertia 0.00262
# kg m^2 reflected through the gear would be J N^2 = 0.00262 * 80^2 = 16.8 kg m^2 at the joint;
# config/wrist.yaml instead applies 0.00262 kg m^2 directly at the joint (the paper's reading,
# the only one its torques fit). Speeds and the 23 N m continuous / 800 W ratings are the
# paper's Table 1 (FFA 20-80); motor speeds are motor-side (joint = rpm * 2 pi / 60 / 80).
# See docs/sizing.md (`orthowrist sizing --config config/catalogue_actuator.yaml --json`).
/**:
  ros__parameters:
    gravity: [0.0, 0.0, -9.81]
    proximal_1:
      mass: 1.1
      com: [0.035, -0.04, 0.02]
      inertia: [0.0024, 0.0016, 0.002, 0.0, 0.0002, 0.0]
    proximal_2:
      mass: 1.1
      com: [0.04, -0.035, 0.02]
      inertia: [0.0016, 0.0024, 0.002, 0.0, 0.0, 0.0002]
    terminal:
      mass: 0.9
      com: [0.0, 0.0, -0.05]
      inertia: [0.0022, 0.0022, 0.001, 0.0, 0.0, 0.0]
    distal:
      mass: 1.0
      com: [0.03, -0.03, -0.04]
      inertia: [0.002, 0.002, 0.0014, 0.0, 0.0, 0.0]
    actuators:
      gear_ratio: 80.0
      inertia_at_joint: 1.48
      max_torque: 74.0
      continuous_torque: 23.0
      max_motor_speed_rpm: 6500.0
      nominal_motor_speed_rpm: 2500.0
      rated_power: 800.0
    tool:
      length: 0.15
    workspace:
      max_tilt: 1.3089969389957472
