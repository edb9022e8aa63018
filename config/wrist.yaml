# Wrist parameters (docs/interface.md schema), SI units and radians.
# Inertial values: representative defaults (docs/model.md: ~1 kg bodies, COM offsets 1-6 cm,
# inertias near 2e-3 kg m^2); the paper's CAD values are not published.
# Actuators: the paper's Table 1 (FFA 20-80), read as the paper does: the printed motor inertia
# 0.00262 kg m^2 applied at the joint (see config/catalogue_actuator.yaml for the reflected one).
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
      inertia_at_joint: 0.00262
      max_torque: 74.0
      continuous_torque: 23.0
      max_motor_speed_rpm: 6500.0
      nominal_motor_speed_rpm: 2500.0
      rated_power: 800.0
    tool:
      length: 0.15
    workspace:
      max_tilt: 1.3089969389957472
