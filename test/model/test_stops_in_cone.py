"""The drive's own stops, rejoins and take-ups stay inside the workspace cone (no ROS).

At full Traj II speed (R = 0.15 m, gamma = 45 deg, V = 1 m/s: up to 6.7 rad/s at the
actuators) a stop at the configured 20 rad/s^2 needs about 1.3 rad, more than the 30 deg the
circle leaves to the 75 deg cone: these tests drive the mode machine with motor_node's
defaults through stops at 24 phases of the circle, rejoins, a reactivation and a second
source stamped ahead, and check every simulated state against the cone plus the command
margin (the safe-stop latch, at the wider state margin, must never be needed).
"""

import math

from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest

from orthowrist_ros.model import kinematics as kin
from orthowrist_ros.model.actuators import DriveLimits, DriveModel, Friction, ServoGains
from orthowrist_ros.model.drive_envelope import DriveEnvelope
from orthowrist_ros.model.drive_modes import (
    DriveModes, FOLLOWING, ModeLimits, RESUMING, STOPPING)
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.dynamics_kernel import PointDynamics
from orthowrist_ros.model.kinematics import actuator_tilt
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.references import HoldReference, plan_rejoin, plan_stop
from orthowrist_ros.model.simulator import CommandReference, WristSimulator

PARAMS = default_parameters()
MODEL = WristModel.from_parameters(PARAMS)
POINT = PointDynamics(MODEL)
ACT = PARAMS.actuators
# motor_node's defaults (nodes/motor_node.py SPECS).
LIMITS = ModeLimits(timeout=0.05, max_step=0.1, max_command_age=1.0, rejoin_velocity=2.0,
                    stop_acceleration=20.0, stop_jerk=400.0)
ENVELOPE = DriveEnvelope(PARAMS.max_tilt, 0.05, 0.15, 2.5 * ACT.max_joint_speed, 2000.0,
                         4.0 * ACT.max_joint_speed, ACT.max_torque)
CONE = ENVELOPE.max_tilt + ENVELOPE.command_margin
RADIUS, GAMMA, SPEED = 0.15, math.pi / 4, 1.0
RATE = SPEED / RADIUS  # [rad/s] of the circle's phase
DT = 0.001
T0 = 10.0


def _traj_two(t):
    # Actuator angles, rates, accelerations of Traj II at full speed, phase RATE t.
    d, sg, cg = RATE * t, math.sin(GAMMA), math.cos(GAMMA)
    v = np.array([[sg * math.cos(d), sg * math.sin(d), -cg]])
    vd = RATE * np.array([[-sg * math.sin(d), sg * math.cos(d), 0.0]])
    vdd = RATE * RATE * np.array([[-sg * math.cos(d), -sg * math.sin(d), 0.0]])
    q, qd, qdd = kin.ik_motion(v, vd, vdd)
    return tuple(q[0, :2]), tuple(qd[0, :2]), tuple(qdd[0, :2])


class _Run:
    """The mode machine of motor_node's defaults, fed Traj II at 1 kHz, every state checked."""

    def __init__(self):
        friction = Friction(0.05, 0.3, 0.01)
        drive = DriveModel(DriveLimits.from_parameters(ACT), ServoGains(400.0, 5.0), friction,
                           True, friction, 50.0)
        self.modes = DriveModes(WristSimulator(MODEL, drive, 1000.0, method='rk2'), ENVELOPE,
                                LIMITS)
        self.modes.reset(T0, _traj_two(0.0)[0])
        self.modes.activate(T0)
        self.max_tilt = 0.0
        self.max_torque = 0.0
        self.refused = []

    def _check(self):
        sim = self.modes.sim
        self.max_tilt = max(self.max_tilt, actuator_tilt(*sim.position))
        self.max_torque = max(self.max_torque, *map(abs, sim.torque))

    def send(self, t, now=None, shift=0.0):
        # The command of Traj II at set-point time t (its plan time t - T0 + shift).
        q, qd, qdd = _traj_two(t - T0 + shift)
        tau = self.modes.sim.point.inverse(q[0], q[1], qd[0], qd[1], qdd[0], qdd[1])
        values = (q[0], q[1], qd[0], qd[1], tau[0], tau[1])
        refused, acc = self.modes.command_reason(t, values)
        if refused is None:
            self.modes.command(t, values, acc, t + 2e-4 if now is None else now)
        else:
            self.refused.append(refused)
        self._check()
        return refused

    def follow(self, start, end):
        t = start
        while t < end - 1e-12:
            self.send(t)
            t += DT
        return t

    def silence(self, start, duration):
        now = start
        while now < start + duration:
            self.modes.tick(now)
            self._check()
            now += DT
        return now


@pytest.mark.parametrize('phase', range(24))
def test_a_command_timeout_at_full_traj_two_speed_stops_and_rejoins_inside_the_cone(phase):
    run = _Run()
    # Two seconds to be at full speed (the take-up blend included), then to the phase.
    reach = T0 + 2.0 + ((2.0 * math.pi * phase / 24 - 2.0 * RATE) % (2.0 * math.pi)) / RATE
    t = run.follow(T0, reach)
    assert run.modes.mode == FOLLOWING
    assert max(map(abs, run.modes.sim.velocity)) > 1.0  # really moving
    now = run.silence(t, 0.6)
    assert run.modes.stops == 1
    run.follow(now, now + 2.5)  # the commands return: rejoined
    modes = run.modes
    assert modes.mode == FOLLOWING and modes.resumes == 1
    assert not modes.safe_stop.latched, modes.safe_stop.reason
    assert run.max_tilt <= CONE, math.degrees(run.max_tilt)
    assert run.max_torque < ACT.max_torque


def test_the_stop_plan_escalates_its_deceleration_only_as_far_as_the_cone_needs():
    # At a phase of the circle (5 of 24) where the actuator-space stop at 20 rad/s^2 runs out
    # of the cone: one doubling of the deceleration keeps it inside.
    q, qd, qdd = _traj_two(2.0 * math.pi * 5 / 24 / RATE)
    ref = CommandReference(0.0, q, qd, (0.0, 0.0), qdd)
    plan = plan_stop(ref, 0.0, 0.0, POINT, ENVELOPE, 20.0, 400.0)
    assert plan.inside and plan.escalation > 1.0 and plan.start == 0.0
    lower = plan_stop(ref, 0.0, 0.0, POINT, ENVELOPE, 20.0 * plan.escalation / 2.0,
                      400.0 * (plan.escalation / 2.0) ** 2)
    assert lower.escalation == 2.0  # half the deceleration is not enough: it doubles back
    # Sampled finely, the chosen path stays inside.
    profile = plan.reference.profile
    for k in range(1001):
        p = profile.at_time(profile.duration * k / 1000)[0]
        assert actuator_tilt(*p) <= CONE + 1e-9
    # From rest nothing escalates.
    rest = CommandReference(0.0, q, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    assert plan_stop(rest, 0.0, 0.0, POINT, ENVELOPE, 20.0, 400.0).escalation == 1.0


def test_a_stop_whose_extrapolation_leaves_the_cone_brakes_earlier():
    # The last command at the rim, moving out at 8 rad/s: followed for the 50 ms of the
    # timeout, its extrapolation leaves the cone; braking at once stays inside.
    bound = ENVELOPE.max_tilt
    q = (math.atan(math.tan(bound) * 0.7), 0.0)
    ref = CommandReference(0.0, q, (8.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    plan = plan_stop(ref, 0.0, 0.05, POINT, ENVELOPE, 20.0, 400.0)
    assert plan.inside and plan.start < 0.05
    assert actuator_tilt(*ref.motion(0.05)[0:2]) > CONE  # what the late brake would follow


def test_no_stop_inside_takes_the_least_tilt_and_says_so():
    # On the rim of the command cone, moving out at the envelope's rate bound.
    q = (CONE - 1e-6, 0.0)
    ref = CommandReference(0.0, q, (ENVELOPE.max_rate, 0.0), (0.0, 0.0), (0.0, 0.0))
    plan = plan_stop(ref, 0.0, 0.0, POINT, ENVELOPE, 20.0, 400.0)
    assert not plan.inside
    assert plan.escalation * 20.0 == pytest.approx(ENVELOPE.max_acceleration)
    # The least tilt is the stop at the envelope's bound: past the rim by about its braking
    # distance v^2 / (2 a) (and the jerk's share), not by the 15 rad of the configured stop.
    v, a = ENVELOPE.max_rate, ENVELOPE.max_acceleration
    assert CONE < plan.max_tilt < CONE + 1.2 * v * v / (2.0 * a)


_ANGLE = st.floats(-1.3, 1.3)
_RATE = st.floats(-8.0, 8.0)


@settings(max_examples=150, deadline=None)
@given(_ANGLE, _ANGLE, _ANGLE, _ANGLE, _RATE, _RATE, st.floats(-40.0, 40.0),
       st.floats(-40.0, 40.0))
def test_a_blend_between_two_references_inside_stays_inside(p1, p2, c1, c2, w1, w2, a1, a2):
    assume(ENVELOPE.in_command_cone(p1, p2) and ENVELOPE.in_command_cone(c1, c2))
    own = HoldReference((p1, p2), (0.0, 0.0))
    # A command moving on a circle of the cone's actuator space would leave it: a command
    # that moves is checked where it is at each instant, as the drive's envelope does.
    command = CommandReference(0.0, (c1, c2), (w1, w2), (0.0, 0.0), (a1, a2))
    blend = plan_rejoin(own, command, 0.0, POINT, ENVELOPE, 2.0, 20.0, 400.0)
    if max(abs(c1 - p1), abs(c2 - p2), abs(w1), abs(w2)) <= 1e-9:
        assert blend is None  # the command is where the wrist rests: nothing to blend
        return
    assert blend.motion(0.0) == pytest.approx((p1, p2, 0.0, 0.0, 0.0, 0.0), abs=1e-9)
    for k in range(41):
        t = blend.end * k / 40
        c = command.motion(t)
        if not ENVELOPE.in_command_cone(c[0], c[1]):
            break  # the extrapolated command itself has left: the envelope's business
        r = blend.motion(t)
        assert ENVELOPE.in_command_cone(r[0], r[1]) or actuator_tilt(r[0], r[1]) <= CONE + 1e-9
        assert 0.0 <= blend.blend(t) <= 1.0 + 1e-9
    end = blend.motion(blend.end)
    assert end == pytest.approx(command.motion(blend.end), abs=1e-6)


def test_reactivation_rejoins_the_commands_instead_of_jumping_onto_them():
    # Deactivate for 1 s while the commands move on, activate: the first command is 1 s of
    # Traj II away; it is blended onto (jerk-limited), not stepped onto at peak torque.
    run = _Run()
    t = run.follow(T0, T0 + 2.0)
    run.modes.deactivate()
    run.modes.activate(t + 1.0)
    run.max_torque = 0.0
    run.follow(t + 1.0, t + 3.5)
    modes = run.modes
    assert modes.takeups == 2 and modes.mode == FOLLOWING and not modes.safe_stop.latched
    assert run.max_torque < 0.5 * ACT.max_torque
    assert run.max_tilt <= CONE


def test_a_second_source_stamped_ahead_is_refused_not_stepped_to():
    # A second publisher of the same trajectory stamped 45 ms ahead (inside the stamp
    # window), at 10 Hz: each of its commands is 45 ms of Traj II away from the stream.
    run = _Run()
    t = run.follow(T0, T0 + 2.0)
    run.max_torque = 0.0
    for k in range(3000):
        if k % 100 == 0:
            run.send(t + 0.045, shift=0.045 + 0.3)  # its own phase, stamped ahead
        run.send(t)
        t += DT
    texts = [str(text) for text in run.refused]
    assert len(texts) == 30 and all('second source' in x for x in texts), texts[:2]
    assert not run.modes.safe_stop.latched and run.modes.stops == 0
    assert run.max_tilt <= math.radians(46.0) and run.max_torque < 0.5 * ACT.max_torque


def test_the_step_bound_learns_the_period_of_each_stream():
    run = _Run()
    t = run.follow(T0, T0 + 0.5)
    assert run.modes.period == pytest.approx(DT)
    run.modes.deactivate()
    run.modes.activate(t + 0.1)
    run.send(t + 0.1)
    assert run.modes.period is None  # a new stream
    # At 100 Hz the stream's own steps are taken (a 10 ms period, not the first one's).
    for k in range(1, 50):
        assert run.send(t + 0.1 + 0.01 * k) is None
    assert run.modes.period == pytest.approx(0.01)
    assert run.modes.mode in (RESUMING, FOLLOWING, STOPPING)


def test_a_faster_start_or_one_short_gap_does_not_narrow_the_window_for_good():
    # The runaway test's stream: 0.1 ms apart at first, then 1 ms at full Traj II speed. The
    # nominal period (1 / rate) is the window's floor.
    run = _Run()
    run.modes.set_limits(LIMITS._replace(period=DT))
    t = run.follow(T0, T0 + 1.0)
    for k in range(20):
        assert run.send(t + 1e-4 * k) is None
    assert run.modes.period == pytest.approx(1e-4)
    t += 2e-3
    for k in range(200):
        assert run.send(t + DT * k) is None, k
    # A stream at rest at 100 Hz with one gap of 1 ms: the learnt period relaxes back to the
    # stream's 10 ms within about 50 commands (1.05 per command).
    modes, q = run.modes, run.modes.sim.position
    modes.deactivate()
    t += 1.0
    modes.activate(t)
    tau = modes.sim.point.inverse(q[0], q[1], 0.0, 0.0, 0.0, 0.0)
    for k in range(120):
        stamp = t + 0.01 * k + (0.009 if k == 40 else 0.0)
        values = (q[0], q[1], 0.0, 0.0, tau[0], tau[1])
        refused, acc = modes.command_reason(stamp, values)
        assert refused is None, (k, refused)
        modes.command(stamp, values, acc, stamp + 2e-4)
        if k == 41:
            assert modes.period == pytest.approx(0.001)
    assert modes.period == pytest.approx(0.01)
