"""CPU per command of motor_node's plant work over Traj II, or its profile (issue 12).

Builds the simulator as motor_node does with its defaults (bench/plant.py's drive, Heun at
1 kHz), feeds it the Traj II commands of `orthowrist bench plant` and reports the process CPU
per command of WristSimulator.advance, joint_state and DriveStatistics.add_step + add_state,
min and median of repeats. No ROS.

    .venv/bin/python tools/profile_plant.py            # CPU per command
    .venv/bin/python tools/profile_plant.py prof       # cProfile, by own time
    .venv/bin/python tools/profile_plant.py loop       # forever, for py-spy --pid
"""

import cProfile
import pstats
import statistics
import sys
import time

from orthowrist_ros.bench.plant import _commands, _drive
from orthowrist_ros.model.dynamics import WristModel
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.simulator import CommandReference, joint_state, WristSimulator
from orthowrist_ros.runtime.drive_statistics import DriveStatistics

PARAMS = default_parameters()
MODEL = WristModel.from_parameters(PARAMS)
DRIVE = _drive(PARAMS)
COMMANDS = _commands(MODEL, None, PARAMS.tool_length)


def _references():
    out, ref = [], None
    for t, q, qd, tau in COMMANDS:
        acc = (0.0, 0.0) if ref is None else ((qd[0] - ref.qd[0]) / (t - ref.stamp),
                                              (qd[1] - ref.qd[1]) / (t - ref.stamp))
        ref = CommandReference(t, q, qd, tau, acc)
        out.append(ref)
    return out


REFERENCES = _references()


def run_advance(record=None):
    """Advance a fresh simulator through every command; keep each state in `record`."""
    sim = WristSimulator(MODEL, DRIVE, 1000.0, q=COMMANDS[0][1], t=COMMANDS[0][0],
                         method='rk2')
    for k in range(1, len(REFERENCES)):
        report = sim.advance(REFERENCES[k].stamp, REFERENCES[k - 1], None)
        if record is not None:
            record.append((REFERENCES[k].stamp, sim.position, sim.velocity, sim.torque,
                           report))


RECORD = []
run_advance(RECORD)


def run_state():
    """Compute joint_state of every recorded state."""
    for _, (q1, q2), (w1, w2), _, _ in RECORD:
        joint_state(q1, q2, w1, w2)


def run_stats():
    """Feed every recorded step and state to a DriveStatistics."""
    stats = DriveStatistics(1.0)
    for t, _, (w1, w2), (tau1, tau2), report in RECORD:
        stats.add_step(report.torque_saturated, report.speed_limited)
        stats.add_state(t, (tau1, tau2), (w1, w2))


def cpu_us(fn, repeats=9):
    """Min and median process CPU [us] per command of fn over `repeats` runs."""
    out = []
    for _ in range(repeats):
        start = time.process_time_ns()
        fn()
        out.append((time.process_time_ns() - start) / len(RECORD) * 1e-3)
    return min(out), statistics.median(out)


def main(mode: str = 'time') -> None:
    """Print the CPU per command, a profile, or loop forever."""
    if mode == 'prof':
        profile = cProfile.Profile()
        profile.runcall(lambda: (run_advance(), run_state(), run_stats()))
        pstats.Stats(profile).sort_stats('tottime').print_stats(20)
    elif mode == 'loop':
        while True:
            run_advance()
            run_state()
            run_stats()
    else:
        for name, fn in (('advance', run_advance), ('joint_state', run_state),
                         ('add_step + add_state', run_stats)):
            low, median = cpu_us(fn)
            print(f'{name:22s} min {low:6.2f} us, median {median:6.2f} us per command')


if __name__ == '__main__':
    from orthowrist_ros.runtime.process_exit import release_at_exit
    release_at_exit()
    main(*sys.argv[1:2])
