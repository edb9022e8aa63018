"""Record the reference bags bags/reference_*.mcap (`make reference-bags`).

Each bag is one run of `.venv/bin/wrist_bringup` with config/wrist.yaml and config/demo.yaml
(Traj II, R = 0.15 m, gamma = 45 deg, 1 kHz, simulated motors) plus a few `-p node:name:=value`
overrides, recorded by the bringup's recorder node (it looks for new topics every 10 ms so
that it catches the first set-points, and flushes only at close: a flush in the middle of the
run stalls the single-threaded executor for a few ms, a gap in the set-point stream that the
simulated drives then catch up on). The wrench case also runs, in this
process, a publisher of a constant `tool_wrench` (the machining force) on the same ROS domain.
A run is recorded again (up to ATTEMPTS runs) when its bag is not a complete run (`record`).
visualization_node runs in every recording, as in wrist_bringup, so that a bag alone draws and
animates the URDF in Foxglove and RViz: `robot_description` and `/tf_static` (transient local)
and `/tf` at its default `tf_rate`. That needs the tf2_msgs package (`make ros-tools`): without
it the script stops before recording, and a bag without those topics is an error.
The parameters the bags were made with are copied to bags/reference_wrist.yaml, which the
replay regression test loads. Every run ends by itself (`duration`), with a SIGKILL fallback.
Names on the command line (e.g. reference_traj2_wrench.mcap) record only those cases.
"""

import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Optional

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BAGS = ROOT / 'bags'
BRINGUP = Path(sys.executable).parent / 'wrist_bringup'  # the venv's entry script
BASE = ['--ros-args', '--params-file', 'config/wrist.yaml', '--params-file', 'config/demo.yaml',
        '-p', 'recorder:output_dir:=bags', '-p', 'recorder:discovery_period:=0.01',
        '-p', 'recorder:flush_interval:=10.0',
        '-p', 'wrist_bringup:visualization:=true', '-p', 'visualization_node:tf:=true']
# What makes a bag draw the URDF by itself (visualization_node's topics).
DRAWN = ('/robot_description', '/tf', '/tf_static')
ONE_REVOLUTION = ['-p', 'trajectory_node:revolutions:=1.0', '-p', 'wrist_bringup:duration:=2.2']
# Constant force [N] at the tool tip in wrist_base (torque 0): a machining load.
WRENCH_FORCE = (20.0, 0.0, 40.0)
WRENCH_RATE = 100.0  # Hz
# The bringup's subscribers of tool_wrench: the load must reach them all before the first
# set-point (DDS discovery between two processes can take over a second on a busy CPU).
WRENCH_READERS = ('dynamics_node', 'motor_node', 'recorder')
END_HOLD = 100  # set-points at rest that end a complete run (the plan ended within it)
ATTEMPTS = 5  # runs of a case before giving up on a complete one
CASES = (
    ('reference_traj2_r015_g45.mcap', [], False),
    ('reference_traj2_wrench.mcap', ONE_REVOLUTION, True),
    ('reference_traj2_ff_off.mcap', ONE_REVOLUTION + ['-p', 'motor_node:feed_forward:=false'],
     False),
)


def _publish_wrench(stop: threading.Event, reached: dict) -> None:
    # reached['ns']: the wall-clock time [ns] at which the load had all its WRENCH_READERS.
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.context import Context
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('machining_load', context=context)
    qos = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    pub = node.create_publisher(WrenchStamped, 'tool_wrench', qos)
    msg = WrenchStamped()
    msg.header.frame_id = 'wrist_base'
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = WRENCH_FORCE
    try:
        while not stop.is_set():
            if 'ns' not in reached and pub.get_subscription_count() >= len(WRENCH_READERS):
                reached['ns'] = time.time_ns()
            msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
            stop.wait(1.0 / WRENCH_RATE)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def record(name: str, extra: list, wrench: bool) -> Optional[str]:
    """Run one case; the bag goes to bags/<name>. Return why it must be recorded again, or None.

    A run on a busy machine may start late and end (`duration`) before the plan and its hold
    did, close the bag with the last set-points still on their way to the recorder, or, in
    the wrench case, run its start without the load (DDS discovery across the two processes).
    """
    (BAGS / name).unlink(missing_ok=True)
    stop = threading.Event()
    thread = None
    reached: dict = {}
    if wrench:
        thread = threading.Thread(target=_publish_wrench, args=(stop, reached), daemon=True)
        thread.start()
        time.sleep(1.0)  # the load is on before the run starts
    cmd = [str(BRINGUP)] + BASE + ['-p', f'recorder:output:={name}'] + extra
    print('$', ' '.join(cmd), flush=True)
    proc = subprocess.Popen(cmd, cwd=ROOT)
    try:
        proc.wait(timeout=60.0)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise SystemExit(f'{name}: wrist_bringup did not end within 60 s (killed)')
    finally:
        stop.set()
        if thread is not None:
            thread.join(timeout=5.0)
    if proc.returncode != 0 or not (BAGS / name).is_file():
        raise SystemExit(f'{name}: wrist_bringup failed ({proc.returncode})')
    return _incomplete(BAGS / name, reached.get('ns') if wrench else 0)


def _incomplete(path: Path, load_ns: Optional[int]) -> Optional[str]:
    # Why the bag is not a reference run, or None. load_ns: when the load had all its
    # WRENCH_READERS [ns, wall clock], None if never, 0 without a load.
    from orthowrist_ros.analysis.bagdata import load_bag
    from orthowrist_ros.bag.reader import bag_info

    topics = {t['name']: t for t in bag_info(path)['topics'] if t['count']}
    missing = sorted(set(DRAWN) - set(topics))
    if missing:
        raise SystemExit(f'{path.name}: the bag has no {", ".join(missing)}')
    count = {name: t['count'] for name, t in topics.items()}
    setpoints, commands = count['/tool_setpoint'], count['/joint_commands']
    if not (commands == count['/torque_commands'] and setpoints - commands <= 2):
        return (f'{setpoints} set-points, {commands} joint and {count["/torque_commands"]} '
                'torque commands: the bag closed with the last ones on their way')
    held = load_bag(path, ['joint_commands']).joint_commands.velocity[-END_HOLD:]
    if np.any(held != 0.0):
        return f'the plan had not ended and held for {END_HOLD} set-points when the run ended'
    if load_ns is None or load_ns >= topics['/tool_setpoint']['first_ns']:
        return (f'the load reached its {len(WRENCH_READERS)} subscribers '
                + ('never' if load_ns is None else 'after the first set-point'))
    return None


def main() -> int:
    """Record every case (or those named) and keep the parameters they were made with."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '77')
    names = sys.argv[1:] or [name for name, _, _ in CASES]
    unknown = sorted(set(names) - {name for name, _, _ in CASES})
    if unknown:
        raise SystemExit(f'no such case: {", ".join(unknown)} (the cases: '
                         f'{", ".join(name for name, _, _ in CASES)})')
    cases = [case for case in CASES if case[0] in names]
    try:
        import tf2_msgs.msg  # noqa: F401 (visualization_node's /tf needs it)
    except ImportError:
        raise SystemExit('no tf2_msgs package, so the bags would have no /tf and /tf_static: '
                         'run `make ros-tools` first (bags/README.md)') from None
    for name, extra, wrench in cases:
        for attempt in range(1, ATTEMPTS + 1):
            why = record(name, extra, wrench)
            if why is None:
                break
            print(f'{name}, run {attempt} of {ATTEMPTS}: {why}', flush=True)
        else:
            raise SystemExit(f'{name}: no complete run in {ATTEMPTS} (the machine too busy?)')
    shutil.copyfile(ROOT / 'config' / 'wrist.yaml', BAGS / 'reference_wrist.yaml')
    for name, _, _ in cases:
        print(f'{name}: {(BAGS / name).stat().st_size} bytes')
    return 0


if __name__ == '__main__':
    sys.exit(main())
