"""trajectory_node's own parameters: the set-point stream's (model/setpoint_stream.py).

Declared once here, as DRIVE_SPECS are in drive_parameters.py; trajectory_node adds the
diagnostics rate, the cycle timing's and ~/follow_joint_trajectory's.
"""

import math

from .parameters import MAX_JOINT_ACCELERATION, Spec

# What a change rebuilds (Spec.rebuilds): the stream's settings, the tick timer, and a goal's
# move being planned (planned again with the values in force: its pre-flight is made of them).
STREAM, TIMER, PLAN = 'stream', 'timer', 'plan'

STREAM_SPECS = (
    # The upper bound: the highest rate with exact stamps and nothing lost where it was
    # measured (docs/performance.md, `bench pipeline --max-rate`), the chain within a core.
    Spec('rate', 1000.0, 'Set-point rate [Hz]', 1.0, 2500.0, rebuilds=(TIMER, STREAM, PLAN)),
    Spec('trajectory', 'two', 'Trajectory started by ~/start (none: goals only)',
         choices=('two', 'one', 'waypoints', 'excitation', 'none'), rebuilds=STREAM),
    Spec('radius', 0.15, 'Path radius R of Traj I / II at the tool tip [m]', 0.001, 10.0,
         rebuilds=STREAM),
    Spec('gamma', math.radians(45.0), 'Traj II cone half-angle [rad]', 0.0, 1.5,
         rebuilds=STREAM),
    Spec('speed', 1.0, 'Tool-tip path speed V [m/s]', 0.001, 10.0, rebuilds=STREAM),
    Spec('revolutions', 1.0, 'Traj II revolutions at constant speed', 0.01, 1000.0,
         rebuilds=STREAM),
    Spec('form', 'intended', "Traj I form ('literal' is the paper's singular print)",
         choices=('intended', 'literal'), rebuilds=STREAM),
    Spec('waypoints', [0.0, 0.0, -1.0, 0.5, 0.0, -0.8660254037844386,
                       0.0, 0.5, -0.8660254037844386, 0.0, 0.0, -1.0],
         'Tool directions x, y, z, x, y, z, ... (unit, wrist_base) of the waypoint trajectory',
         -1.0, 1.0, rebuilds=STREAM),
    Spec('ramp_acceleration', 5.0, 'Path speed ramp: tool-tip acceleration [m/s^2]',
         0.001, 1.0e4, rebuilds=STREAM),
    Spec('ramp_jerk', 250.0, 'Path speed ramp: tool-tip jerk [m/s^3]', 0.001, 1.0e6,
         rebuilds=STREAM),
    Spec('move_velocity', 3.0, 'Point-to-point moves: actuator rate limit [rad/s]',
         0.001, 100.0, rebuilds=(STREAM, PLAN)),
    Spec('move_acceleration', 40.0, 'Point-to-point moves: acceleration limit [rad/s^2]',
         0.001, 1.0e5, rebuilds=(STREAM, PLAN)),
    Spec('move_jerk', 1500.0, 'Point-to-point moves: jerk limit [rad/s^3]', 0.001, 1.0e7,
         rebuilds=(STREAM, PLAN)),
    Spec('pause_acceleration', 4.0, 'Pause/stop: limit of the time-scaling rate change '
         '[1/s^2]', 0.001, 1.0e4, rebuilds=STREAM),
    Spec('pause_jerk', 40.0, 'Pause/stop: jerk of the time scaling [1/s^3]', 0.001, 1.0e6,
         rebuilds=STREAM),
    Spec('max_backlog', 0.5, 'Oldest tick a stall may leave to catch up on [s]; beyond it the '
         'stream skips to the last tick due', 0.0, 10.0, rebuilds=STREAM),
    Spec('goal_interval', 0.02, 'Shortest time between two tool_direction_goal plans [s]; '
         'goals coming faster are replaced by the newest (0: one plan per tick at most)',
         0.0, 10.0, rebuilds=STREAM),
    MAX_JOINT_ACCELERATION,
    Spec('autostart', False, 'Start the trajectory as soon as the node is up'),
    Spec('start_subscribers', 0, 'Hold the first set-point until tool_setpoint has this many '
         'matched subscriptions (e.g. ik_node, a recorder), at most start_wait (0: no wait)',
         0, 100, rebuilds=STREAM),
    Spec('start_wait', 2.0, 'Longest hold for start_subscribers [s]; then the stream starts '
         'anyway, with a warning and the count in the state status', 0.0, 60.0,
         rebuilds=STREAM),
)
