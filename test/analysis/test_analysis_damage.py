"""The analysis commands on a damaged bag: the damage on their normal output, exit 1 unless
--accept-damaged (a truncated file, a damaged chunk, messages the recorder lost)."""

import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from mcap.reader import make_reader

from orthowrist_ros.analysis import bagdata
from orthowrist_ros.bag.reader import BagReader
from orthowrist_ros.bag.recover import recover
from orthowrist_ros.bag.writer import Rosbag2McapWriter
from orthowrist_ros.cli import main
from orthowrist_ros.model.parameters import default_parameters
from orthowrist_ros.model.limits import RampLimits
from orthowrist_ros.model.path_laws import traj_two

TRAJ = traj_two(0.15, math.radians(45.0), ramp=RampLimits())


def _copy(source: Path, target: Path, drop=lambda k, topic: False, text=None) -> dict:
    """Copy a bag in chunks of 64 KiB, leaving out the messages drop(k, topic) names.

    The copy is closed with the counts of every message of `source` as what its recorder
    received (custom_data orthowrist.received, or `text` in their place); returns them.
    """
    received = {}
    with Rosbag2McapWriter(target, chunk_size=1 << 16) as writer:
        ids = {}
        for k, msg in enumerate(BagReader(source).messages()):
            ch = msg.channel
            if ch.id not in ids:
                ids[ch.id] = writer.add_topic(ch.topic, ch.type_name, ch.qos_profiles_yaml,
                                              ch.type_hash or None, ch.definition)
            received[ch.topic] = received.get(ch.topic, 0) + 1
            if not drop(k, ch.topic):
                writer.write(ids[ch.id], msg.data, msg.log_time_ns, msg.publish_time_ns)
        writer.close(custom_data={'orthowrist.received':
                                  json.dumps(received) if text is None else text})
    return received


@pytest.fixture(scope='module')
def model_bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('damage') / 'model.mcap'
    bagdata.write_model_bag(path, default_parameters(), [TRAJ], seed=3)
    return path


@pytest.fixture(scope='module')
def clean(model_bag) -> Path:
    """The model bag as a recorder writes it: chunks of 64 KiB, its received counts."""
    path = model_bag.with_name('clean.mcap')
    _copy(model_bag, path)
    return path


def _chunks(path: Path):
    with open(path, 'rb') as stream:
        return make_reader(stream).get_summary().chunk_indexes


@pytest.fixture(scope='module')
def damaged(clean, tmp_path_factory) -> dict:
    """Name -> (bag, a text its damage lines hold): truncated, a chunk damaged, lost ones."""
    out = tmp_path_factory.mktemp('damaged')
    data = clean.read_bytes()
    chunks = _chunks(clean)
    assert len(chunks) >= 4
    bags = {}
    # cut inside the third chunk: the file ends before its DataEnd record
    cut = chunks[2].chunk_start_offset + chunks[2].chunk_length // 2
    (out / 'truncated.mcap').write_bytes(data[:cut])
    bags['truncated'] = (out / 'truncated.mcap', 'truncated record')
    # bytes of the second chunk's records overwritten: its CRC (or its compression) fails
    middle = bytearray(data)
    start = chunks[1].chunk_start_offset + chunks[1].chunk_length // 2
    middle[start:start + 64] = bytes(64)
    (out / 'chunk.mcap').write_bytes(bytes(middle))
    bags['chunk'] = (out / 'chunk.mcap', 'unreadable)')
    # a closed bag whose recorder received more than it wrote (a full queue)
    _copy(clean, out / 'lost.mcap', lambda k, topic: topic == '/joint_states' and k % 7 == 0)
    bags['lost'] = (out / 'lost.mcap', 'lost)')
    return bags


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_a_clean_bag_reports_no_damage(clean, tmp_path):
    assert bagdata.load_bag(clean).damage == []
    code, out, err = _run(['report', str(clean)])
    assert code == 0 and 'DAMAGED' not in out + err


@pytest.mark.parametrize('kind', ['truncated', 'chunk', 'lost'])
def test_report_says_the_damage_and_exits_1_unless_accepted(damaged, kind):
    bag, what = damaged[kind]
    code, out, err = _run(['report', str(bag)])
    assert code == 1, err
    lines = [line for line in out.splitlines() if line.startswith('DAMAGED: ')]
    assert lines and any(what in line for line in lines), out
    assert '--accept-damaged' in err
    code, out2, _ = _run(['report', str(bag), '--accept-damaged'])
    assert code == 0 and [line for line in out2.splitlines()
                          if line.startswith('DAMAGED: ')] == lines
    code, text, _ = _run(['report', str(bag), '--json'])
    assert code == 1 and json.loads(text)['damage'] == [line[9:] for line in lines]


def test_the_damaged_chunk_and_the_lost_ones_are_counted(damaged, clean):
    total = bagdata.load_bag(clean).counts['/joint_states']
    chunk = bagdata.load_bag(damaged['chunk'][0])
    assert any('chunk' in line for line in chunk.damage)  # the reader's own line
    short = total - chunk.counts['/joint_states']
    assert short > 0 and any(
        f'/joint_states: {total - short} of the {total} messages the bag lists are readable '
        f'({short} unreadable)' in line for line in chunk.damage), chunk.damage
    lost = bagdata.load_bag(damaged['lost'][0])
    n = lost.counts['/joint_states']
    assert any(f'/joint_states: {n} of {total} received messages recorded ({total - n} lost)'
               in line for line in lost.damage), lost.damage


def test_identify_and_animate_exit_1_on_a_damaged_bag(damaged, tmp_path):
    bag, _ = damaged['lost']
    out = tmp_path / 'identified.yaml'
    code, text, err = _run(['identify', str(bag), '--out', str(out), '--quiet'])
    assert code == 1 and 'DAMAGED: ' in text and '--accept-damaged' in err
    assert 'DAMAGED (identified from the readable part)' in out.read_text()
    code, text, _ = _run(['identify', str(bag), '--out', str(out), '--quiet', '--json'])
    assert code == 1 and any('lost)' in line for line in json.loads(text)['damage'])
    assert _run(['identify', str(bag), '--out', str(out), '--quiet',
                 '--accept-damaged'])[0] == 0
    gif = tmp_path / 'a.gif'
    args = ['animate', str(damaged['truncated'][0]), '--out', str(gif), '--start', '0.0',
            '--end', '0.1', '--fps', '10', '--width', '3', '--dpi', '40', '--quiet']
    code, text, err = _run(args)
    assert code == 1 and 'DAMAGED: ' in text and gif.is_file()
    assert _run(args + ['--accept-damaged'])[0] == 0


def test_a_recovered_bag_still_says_what_its_recorder_lost(damaged, tmp_path):
    bag, _ = damaged['lost']
    report = recover(bag, tmp_path / 'recovered.mcap')
    code, out, _ = _run(['report', report['output']])
    assert code == 1 and 'lost)' in out


def test_received_counts_that_do_not_parse_are_damage(clean, tmp_path):
    """What the recorder lost is unknown then: never reported as no loss."""
    bag = tmp_path / 'garbled.mcap'
    _copy(clean, bag, text='{/joint_states: [')
    damage = bagdata.load_bag(bag).damage
    assert len(damage) == 1 and 'do not parse' in damage[0], damage
    assert _run(['report', str(bag)])[0] == 1
