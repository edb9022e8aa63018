"""motor_node's drive parameters: the servo, the friction, the stop and rejoin, the envelope.

Declared once here (as PLANT_SPECS in plant_parameters.py), each naming what a change
rebuilds (Spec.rebuilds): the groups below, one handler of MotorNode each.
"""

from .parameters import Spec

# What a parameter change rebuilds (Spec.rebuilds), each group one handler of MotorNode.
DRIVE = 'drive'  # the simulator and its drive model (the state kept)
MODE_LIMITS = 'mode_limits'  # the mode machine's timeouts, stop and rejoin limits
PER_MESSAGE = 'per_message'  # the plain values every command reads
ENVELOPE = 'envelope'  # the safety envelope
TICK_TIMER = 'tick_timer'  # the timer of the ticks without commands
WATCHDOG = 'watchdog'  # the command timeout's timer and the input monitors
STATISTICS = 'statistics'  # the delivered-torque statistics

DRIVE_SPECS = (
    Spec('rate', 1000.0, 'Simulation tick and joint_states rate without commands [Hz]',
         1.0, 2000.0, rebuilds=(MODE_LIMITS, TICK_TIMER)),
    # At most 20 kHz: 20 integration substeps per 1 kHz command, well within a core.
    Spec('internal_rate', 1000.0, 'Integration and drive servo rate [Hz]', 1000.0, 20000.0,
         rebuilds=DRIVE),
    Spec('integrator', 'rk2', 'Integration method of the simulated wrist (rk2: Heun)',
         choices=('rk2', 'rk4', 'euler'), rebuilds=DRIVE),
    Spec('kp', 400.0, 'Drive position gain [N m/rad] (26 Hz, critically damped with the '
         "default wrist's ~0.015 kg m^2 at the joint); with kd, speed_limit_gain and "
         "friction.viscous it must keep the integrator stable on the wrist's inertia "
         '(model/servo_stability.py)', 0.0, 1.0e6, rebuilds=DRIVE),
    Spec('kd', 5.0, 'Drive velocity gain [N m s/rad] (stability: see kp)', 0.0, 1.0e5,
         rebuilds=DRIVE),
    Spec('feed_forward', True, 'Add the feed-forward torque of torque_commands', rebuilds=DRIVE),
    Spec('plant_wrench', True,
         'Apply tool_wrench to the simulated wrist, as the cutting load acts on the real one',
         rebuilds=PER_MESSAGE),
    Spec('friction.viscous', 0.05, 'Gear viscous friction [N m s/rad]', 0.0, 100.0,
         rebuilds=DRIVE),
    Spec('friction.coulomb', 0.3, 'Gear Coulomb friction [N m]', 0.0, 100.0, rebuilds=DRIVE),
    Spec('friction.smoothing_speed', 0.01,
         'Speed over which the Coulomb friction builds up (tanh) [rad/s]', 1e-5, 10.0,
         rebuilds=DRIVE),
    Spec('friction_compensation', True,
         'Drive adds its identified friction model (the friction.* values) as feed-forward',
         rebuilds=DRIVE),
    Spec('speed_limit_gain', 50.0, 'Gain of the speed limiter on max joint speed [N m s/rad]',
         0.0, 1.0e4, rebuilds=DRIVE),
    Spec('command_timeout', 0.05,
         'No torque_commands for this long [s] (node clock) starts a controlled stop',
         0.001, 60.0, rebuilds=(MODE_LIMITS, WATCHDOG)),
    Spec('stop_acceleration', 20.0, 'Deceleration limit of the controlled stop [rad/s^2]',
         0.01, 1.0e4, rebuilds=MODE_LIMITS),
    Spec('stop_jerk', 400.0, 'Jerk limit of the controlled stop [rad/s^3]', 0.01, 1.0e6,
         rebuilds=MODE_LIMITS),
    Spec('rejoin_velocity', 2.0, 'Commands resuming after a stop: rate limit of the catch-up '
         'onto them [rad/s] (its acceleration and jerk are the stop limits)', 0.01, 100.0,
         rebuilds=MODE_LIMITS),
    Spec('max_step', 0.1, 'Longest simulated interval per update [s]; a longer gap in the '
         'set-point time is a time jump (state held)', 0.001, 1.0, rebuilds=MODE_LIMITS),
    Spec('max_command_lead', 0.1, "A torque command stamped further ahead of this node's "
         'clock [s] is refused (clock skew allowed)', 0.0, 10.0, rebuilds=PER_MESSAGE),
    Spec('max_command_age', 1.0, 'A torque command stamped further in the past [s] is '
         "refused (covers a source's stall catch-up, trajectory max_backlog)", 0.01, 10.0,
         rebuilds=(MODE_LIMITS, PER_MESSAGE)),
    Spec('envelope.command_margin', 0.05, 'Commands tilting the tool beyond '
         'workspace.max_tilt + this [rad] are refused', 0.0, 0.5, rebuilds=ENVELOPE),
    Spec('envelope.state_margin', 0.15, 'A wrist tilting beyond workspace.max_tilt + this '
         '[rad] latches a safe stop', 0.0, 0.5, rebuilds=ENVELOPE),
    Spec('envelope.speed_factor', 2.5, 'Commanded actuator rates beyond this times the max '
         'joint speed are refused', 1.0, 10.0, rebuilds=ENVELOPE),
    Spec('envelope.max_acceleration', 2000.0, 'Actuator accelerations implied by two '
         'commands beyond this [rad/s^2] are refused', 1.0, 1.0e5, rebuilds=ENVELOPE),
    Spec('envelope.state_speed_factor', 4.0, 'A wrist moving faster than this times the max '
         'joint speed latches a safe stop', 1.0, 20.0, rebuilds=ENVELOPE),
    Spec('initial_position', [0.0, 0.0], 'Actuator angles at configure [rad]', -1.5, 1.5, 2),
    Spec('rms_window', 1.0, 'Window of the delivered RMS torque [s]', 0.01, 3600.0,
         rebuilds=STATISTICS),
)
