"""The end of a run, whatever ends it: a closed terminal (SIGHUP) or SIGTERM ends every
executable as Ctrl-C does (the bag closed, the summary printed, status 0), and a recording
that fails (a file size limit, as a full disk) makes wrist_bringup say so and exit 1."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rclpy.serialization import serialize_message

from helpers import catches, dump_stacks, ROOT, ros_env, stop_process
from orthowrist_ros.bag.reader import BagReader
from orthowrist_ros.bag.writer import Rosbag2McapWriter

pytestmark = [pytest.mark.ros, pytest.mark.slow]
BIN = Path(sys.executable).parent
CONFIG = ROOT / 'config' / 'wrist.yaml'
CHAIN = ('trajectory_node', 'ik_node', 'dynamics_node', 'motor_node', 'visualization_node')


def _small_bag(path: Path) -> Path:
    from sensor_msgs.msg import JointState

    with Rosbag2McapWriter(path) as writer:
        ch = writer.add_topic('/replayed', 'sensor_msgs/msg/JointState')
        for i in range(20):
            msg = JointState(name=['actuator_1'], position=[0.1 * i])
            msg.header.stamp.sec = 100 + i
            writer.write(ch, serialize_message(msg), (100 + i) * 10 ** 9)
    return path


def _commands(tmp: Path) -> dict:
    """Name -> (command, the signal that ends it): every executable, and two of them twice."""
    bag = _small_bag(tmp / 'small.mcap')
    files = ['--ros-args', '--params-file', str(CONFIG)]
    out = {name: ([str(BIN / name), *files], signal.SIGHUP) for name in CHAIN}
    for sig in (signal.SIGHUP, signal.SIGTERM):
        tag = sig.name.lower()
        out[f'recorder_node {tag}'] = ([
            str(BIN / 'recorder_node'), *files, '-r', f'__ns:=/{tag}',
            '-p', f'output_dir:={tmp}', '-p', f'output:=recorder_{tag}.mcap'], sig)
        # under a namespace -p NODE:... reaches no node: a file keyed /**/NODE (docs/interface.md)
        overrides = tmp / f'bringup_{tag}.yaml'
        overrides.write_text(yaml.safe_dump({
            '/**/wrist_bringup': {'ros__parameters': {'visualization': False}},
            '/**/recorder': {'ros__parameters': {'output_dir': str(tmp),
                                                 'output': f'bringup_{tag}.mcap'}}}))
        out[f'wrist_bringup {tag}'] = ([
            str(BIN / 'wrist_bringup'), *files, '--params-file', str(overrides),
            '-r', f'__ns:=/{tag}'], sig)
    out['player_node'] = ([str(BIN / 'player_node'), '--ros-args', '-p', f'bag:={bag}',
                           '-p', 'loop:=true'], signal.SIGHUP)
    out['orthowrist bag play'] = ([str(BIN / 'orthowrist'), 'bag', 'play', str(bag), '--loop',
                                   '--delay', '0'], signal.SIGHUP)
    return out


TAGS = ('sighup', 'sigterm')


def _read(log) -> str:
    with open(log.name) as f:
        return f.read()


def _teardown_hung(text: str) -> bool:
    """Whether a process's output ends with process_exit.bounded_teardown's stack dump."""
    tail = text[text.rfind('Timeout ('):] if 'Timeout (' in text else ''
    return any(f'in {call}' in tail for call in ('destroy_node', 'try_shutdown', 'shutdown'))


def test_sighup_and_sigterm_end_every_executable_as_sigint_does(domain_id, tmp_path):
    """A closed terminal (SIGHUP) used to kill them (status 129, no summary, bag not closed)."""
    env = dict(ros_env(domain_id), PYTHONUNBUFFERED='1')
    procs, logs = {}, {}
    try:
        for name, (cmd, sig) in _commands(tmp_path).items():
            logs[name] = open(tmp_path / (name.replace(' ', '_') + '.log'), 'w+')
            procs[name] = (subprocess.Popen(cmd, env=env, stdout=logs[name], cwd=tmp_path,
                                            stderr=subprocess.STDOUT, text=True), sig)
        # up: each has its handler of the signal in place (spin_nodes installs it)
        deadline = time.monotonic() + 90.0
        waiting = dict(procs)
        while waiting and time.monotonic() < deadline:
            waiting = {n: (p, s) for n, (p, s) in waiting.items()
                       if p.poll() is None and not catches(p.pid, s)}
            time.sleep(0.1)
        # the recorders see their topics (on a loaded host well after their handler is set)
        recording = {f'recorder_node {tag}': 'recording /diagnostics' for tag in TAGS}
        recording.update({f'wrist_bringup {tag}': f'recording /{tag}/joint_states'
                          for tag in TAGS})
        deadline = time.monotonic() + 60.0
        while recording and time.monotonic() < deadline:
            recording = {n: text for n, text in recording.items()
                         if procs[n][0].poll() is None and text not in _read(logs[n])}
            time.sleep(0.1)
        time.sleep(1.0)  # and some of their messages
        for name, (proc, sig) in procs.items():
            if proc.poll() is None:
                proc.send_signal(sig)
        deadline = time.monotonic() + 60.0
        while any(p.poll() is None for p, _ in procs.values()) \
                and time.monotonic() < deadline:
            time.sleep(0.1)
        dump_stacks([p.pid for p, _ in procs.values() if p.poll() is None])
    finally:
        for proc, _ in procs.values():
            stop_process(proc)
        output = {}
        for name, log in logs.items():
            log.seek(0)
            output[name] = log.read()
            log.close()
    assert not waiting, f'never handled their signal: {sorted(waiting)}'
    assert not recording, f'never recorded: {recording}'
    for name, (proc, sig) in procs.items():
        if proc.returncode == 1 and _teardown_hung(output[name]):
            continue  # stopped cleanly, then the middleware's teardown hung: bounded, status 1
        assert proc.returncode == 0, f'{name} after {sig.name}: {proc.returncode}\n' \
            + output[name][-3000:]
    for tag in ('sighup', 'sigterm'):
        result = json.loads([line for line in output[f'recorder_node {tag}'].splitlines()
                             if line.startswith('{')][-1])
        assert result['error'] is None and result['lost'] == 0
        assert '/diagnostics' in result['topics']
        text = output[f'wrist_bringup {tag}']
        assert 'wrist_bringup summary' in text
        assert re.search(rf'recorded to: {tmp_path}/bringup_{tag}\.mcap \(\d+ of \d+ messages '
                         r'written, 0 lost\)', text), text[-3000:]
        for bag in (f'recorder_{tag}.mcap', f'bringup_{tag}.mcap'):
            reader = BagReader(tmp_path / bag, strict=True)
            assert sum(1 for _ in reader.messages()) > 0 and reader.complete, bag
    assert 'played ' in output['orthowrist bag play']


def test_wrist_bringup_exits_1_when_its_recording_fails(domain_id, tmp_path):
    """RLIMIT_FSIZE in the process (as a full disk): the wrist runs on, the recording stops
    with exact counts, the summary says what was lost and the status is 1 (it was 0)."""
    import resource

    # Below what 6 s at 1 kHz write even at half the rate (a loaded machine): the limit is met
    # during the run, not only by the summary at the close.
    limit = 1 << 20

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # so that write() raises EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    bag = tmp_path / 'limited.mcap'
    cmd = [str(BIN / 'wrist_bringup'), '--ros-args', '--params-file', str(CONFIG),
           '--params-file', str(ROOT / 'config' / 'demo.yaml'),
           '-p', 'wrist_bringup:duration:=6.0', '-p', 'wrist_bringup:summary_json:=true',
           '-p', f'recorder:output_dir:={tmp_path}', '-p', f'recorder:output:={bag.name}',
           '-p', 'recorder:compression:=none', '-p', 'recorder:flush_interval:=0.1']
    proc = subprocess.Popen(cmd, env=dict(ros_env(domain_id), PYTHONUNBUFFERED='1'),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=limited, cwd=tmp_path)
    try:
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        stop_process(proc)
    assert proc.returncode == 1, stderr[-3000:]
    summary = json.loads(stdout[stdout.index('{'):])
    recording = summary['recording']
    assert 'File too large' in recording['error'] and str(bag) in recording['error']
    readable = sum(1 for _ in BagReader(bag).messages())
    assert recording['written'] == readable > 0
    assert recording['lost'] == recording['received'] - readable > 0
    assert os.path.getsize(bag) <= limit and 'recording stopped' in stderr
    # the wrist ran on to the end of the run
    assert summary['setpoint_span_s'] > 4.0


def test_wrist_bringup_exits_1_when_its_bag_cannot_be_created(domain_id, tmp_path):
    """An output that exists is refused (the recorder never writes over a bag): status 1."""
    bag = tmp_path / 'exists.mcap'
    bag.write_bytes(b'not to be overwritten')
    cmd = [str(BIN / 'wrist_bringup'), '--ros-args', '--params-file', str(CONFIG),
           '-p', 'wrist_bringup:duration:=1.0', '-p', f'recorder:output_dir:={tmp_path}',
           '-p', f'recorder:output:={bag.name}']
    proc = subprocess.run(cmd, env=ros_env(domain_id), capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert any(line.startswith('wrist_bringup: ') and f'bag {bag} exists' in line
               for line in proc.stderr.splitlines()), proc.stderr[-3000:]
    assert 'Traceback' not in proc.stderr and 'wrist_bringup summary' not in proc.stdout
    assert bag.read_bytes() == b'not to be overwritten'
