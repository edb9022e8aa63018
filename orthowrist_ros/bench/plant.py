"""The simulated plant's error against its substeps: what `internal_rate` motor_node can use.

Plain model code, no ROS. Each case streams 1 kHz commands as the chain makes them (Traj II, R
= 0.15 m, gamma = 45 deg, V = 1 m/s, ramps included: kinematics.ik_point, the feed-forward of
PointDynamics.torques) into a WristSimulator as motor_node does (a CommandReference per
command, its acceleration from the last two commands' rates), once at the reference rate
(20 substeps per command, 20 kHz) and once per candidate rate, and compares the joint_states
the motor would publish at every command stamp: actuator angles [rad], rates [rad/s] and
delivered torques [N m]. Cases:

- `traj2`: the path alone;
- `machining`: the same with the reference bags' constant tool-tip force (20, 0, 40) N in the
  feed-forward and on the plant (its moment at the plant's present direction, as motor_node);
- `stop`: the commands cease at full speed; a command timeout later the drives brake along
  the controlled stop's jerk-limited profile (StopReference) and hold against gravity 0.5 s;
- `saturation`: a runaway command (20 rad/s, 200 N m), clamped at the peak torque and held at
  max speed by the speed limiter.

Every candidate is also compared with a second method, RK4 at 20 kHz, against which the
20-substep Euler reference is itself 1.6e-5 rad off on the paths (Euler is first order: the
former default, 5 substeps, is 4.8e-5 rad off, as much as the tracking error). The RK
schemes add substeps where the damping is stiff (model/simulator.py). Also the CPU time per
1 ms advance on the path (median of repeats, this machine); docs/performance.md has the
figures.
"""

import math
import time
from typing import Dict, List, Optional, Sequence

from ..model.actuators import DriveLimits, DriveModel, Friction, ServoGains, stop_profile
from ..model.dynamics import WristModel
from ..model.dynamics_kernel import PointDynamics, tool_tip_moment_point
from ..model.kinematics import forward_motion_point, ik_point
from ..model.parameters import default_parameters
from ..model.simulator import CommandReference, StopReference, WristSimulator
from ..model.limits import RampLimits
from ..model.path_laws import traj_two

REFERENCE_RATE = 20000.0  # [Hz]: 20 substeps per 1 kHz command
# (internal rate [Hz], method): Euler at 5 kHz was the default before; Heun (rk2) at 1 kHz is.
CANDIDATES = ((1000.0, 'euler'), (2000.0, 'euler'), (5000.0, 'euler'), (1000.0, 'rk2'),
              (2000.0, 'rk2'), (1000.0, 'rk4'), (2000.0, 'rk4'))
MACHINING_FORCE = (20.0, 0.0, 40.0)  # [N] in wrist_base, as bags/make_reference_bags.py
COMMAND_RATE = 1000.0  # [Hz]
STOP_AFTER = 1.0  # [s] of commands before the stop case's commands cease
COMMAND_TIMEOUT = 0.05  # [s], motor_node's default
STOP_ACCELERATION, STOP_JERK = 20.0, 400.0  # motor_node's defaults


def _drive(params) -> DriveModel:
    # motor_node's defaults: kp 400, kd 5, friction 0.05 / 0.3 / 0.01, compensated.
    friction = Friction(0.05, 0.3, 0.01)
    return DriveModel(DriveLimits.from_parameters(params.actuators), ServoGains(400.0, 5.0),
                      friction, True, friction, 50.0)


def _commands(model: WristModel, force: Optional[Sequence[float]], tool_length: float,
              until: Optional[float] = None) -> List[tuple]:
    """(stamp [s], (q1, q2), (qd1, qd2), (tau1, tau2)) at 1 kHz over Traj II."""
    point = PointDynamics(model)
    plan = traj_two(0.15, math.radians(45.0), 1.0, 1.0, RampLimits(5.0, 250.0))
    end = plan.duration if until is None else min(until, plan.duration)
    out = []
    for k in range(int(end * COMMAND_RATE) + 1):
        t = k / COMMAND_RATE
        v, vd, vdd = plan.sample_point(t)
        q, qd, qdd = ik_point(v, vd, vdd)
        ext = None if force is None else tool_tip_moment_point(v, force, tool_length)
        out.append((t, (q[0], q[1]), (qd[0], qd[1]), point.torques(q, qd, qdd, ext)))
    return out


def _runaway_commands() -> List[tuple]:
    """Return a runaway command (test_faults_saturation): 20 rad/s, 200 N m for 2 ms, 60 ms."""
    rate = 20.0  # [rad/s], 2.4 times the max joint speed
    return [(k / COMMAND_RATE, (rate * k / COMMAND_RATE, 0.0), (rate, 0.0),
             (200.0 if k < 2 else 0.0, 0.0)) for k in range(61)]


def _run(model, drive, rate: float, commands: List[tuple], force, tool_length: float,
         stop_hold: Optional[float] = None, method: str = 'euler') -> List[tuple]:
    """Joint states (q1, q2, w1, w2, tau1, tau2) at every command stamp (and the stop's)."""
    t0, q0 = commands[0][0], commands[0][1]
    sim = WristSimulator(model, drive, rate, q=q0, t=t0, method=method)
    states = []
    ref = None

    def advance(t_end: float, reference) -> None:
        ext = None
        if force is not None:
            v = forward_motion_point(sim.position, sim.velocity, (0.0, 0.0))[0]
            ext = tool_tip_moment_point(v, force, tool_length)
        sim.advance(t_end, reference, ext)
        states.append(sim.position + sim.velocity + sim.torque)

    for t, q, qd, tau in commands:
        if ref is not None:
            advance(t, ref)
        acc = (0.0, 0.0) if ref is None else ((qd[0] - ref.qd[0]) / (t - ref.stamp),
                                              (qd[1] - ref.qd[1]) / (t - ref.stamp))
        ref = CommandReference(t, q, qd, tau, acc)
    if stop_hold is not None:
        # A command timeout: follow the last command, then brake from its state and hold.
        t_stop = ref.stamp + COMMAND_TIMEOUT
        t = ref.stamp
        while t < t_stop - 1e-12:
            t += 1.0 / COMMAND_RATE
            advance(t, ref)
        q1, q2, w1, w2, _, _ = ref.at(t)
        profile = stop_profile((q1, q2), (w1, w2), ref.qdd, STOP_ACCELERATION, STOP_JERK)
        stop = StopReference(t, profile, sim.point)
        for k in range(1, int((profile.duration + stop_hold) * COMMAND_RATE) + 1):
            advance(t + k / COMMAND_RATE, stop)
    return states


def _errors(states: List[tuple], truth: List[tuple]) -> Dict[str, float]:
    n = min(len(states), len(truth))
    dq = max(max(abs(states[k][i] - truth[k][i]) for i in (0, 1)) for k in range(n))
    dw = max(max(abs(states[k][i] - truth[k][i]) for i in (2, 3)) for k in range(n))
    dt = max(max(abs(states[k][i] - truth[k][i]) for i in (4, 5)) for k in range(n))
    return {'max_position_error_rad': dq, 'max_rate_error_rad_s': dw,
            'max_torque_error_Nm': dt, 'samples': n}


def _cpu_us(model, drive, rate: float, commands: List[tuple], method: str,
            repeats: int = 5) -> float:
    """Median CPU [us] per 1 ms advance at `rate` with `method`."""
    times = []
    for _ in range(repeats):
        start = time.thread_time_ns()
        _run(model, drive, rate, commands, None, 0.0, None, method)
        times.append((time.thread_time_ns() - start) / (len(commands) - 1) * 1e-3)
    times.sort()
    return times[len(times) // 2]


def bench_plant(candidates: Sequence[tuple] = CANDIDATES) -> dict:
    """Error of each (internal rate, method) against 20 substeps per case; CPU per command.

    The reference (semi-implicit Euler at REFERENCE_RATE) is itself checked against a second
    method, RK4 at the same rate ('reference_error').
    """
    params = default_parameters()
    model = WristModel.from_parameters(params)
    drive = _drive(params)
    length = params.tool_length
    cases = {
        'traj2': (_commands(model, None, length), None, None),
        'machining': (_commands(model, MACHINING_FORCE, length), MACHINING_FORCE, None),
        'stop': (_commands(model, None, length, until=STOP_AFTER), None, 0.5),
        'saturation': (_runaway_commands(), None, None),
    }
    out: Dict[str, dict] = {'reference_rate_hz': REFERENCE_RATE, 'reference_method': 'euler',
                            'second_method': 'rk4', 'cases': {}}
    for name, (commands, force, hold) in cases.items():
        truth = _run(model, drive, REFERENCE_RATE, commands, force, length, hold)
        second = _run(model, drive, REFERENCE_RATE, commands, force, length, hold, 'rk4')
        peak = max(max(abs(s[0]), abs(s[1])) for s in truth)
        rows = {}
        for rate, method in candidates:
            states = _run(model, drive, rate, commands, force, length, hold, method)
            rows[f'{method} {rate:g} Hz'] = {'vs_20_substeps': _errors(states, truth),
                                             'vs_rk4_20_khz': _errors(states, second)}
        out['cases'][name] = {'commands': len(commands), 'peak_angle_rad': peak,
                              'reference_vs_rk4_20_khz': _errors(truth, second),
                              'candidates': rows}
    short = cases['traj2'][0][:500]
    out['cpu_us_per_command'] = {f'{method} {rate:g} Hz': _cpu_us(model, drive, rate, short,
                                                                  method)
                                 for rate, method in tuple(candidates)
                                 + ((REFERENCE_RATE, 'euler'),)}
    return out
