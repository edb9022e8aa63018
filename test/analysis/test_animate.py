"""`orthowrist animate`: a reference bag to a short GIF whose frames differ; bad arguments."""

import shutil

import numpy as np
import pytest

from helpers import ROOT
from orthowrist_ros.analysis.animate import frame_times
from orthowrist_ros.cli import main

DEMO_BAG = ROOT / 'bags' / 'reference_traj2_r015_g45.mcap'
WRENCH_BAG = ROOT / 'bags' / 'reference_traj2_wrench.mcap'


def _frames(path):
    from PIL import Image

    with Image.open(path) as im:
        out = []
        for k in range(im.n_frames):
            im.seek(k)
            out.append(np.asarray(im.convert('RGB'), dtype=np.int16))
    return out


def test_animate_a_reference_bag_to_a_gif_whose_frames_differ(tmp_path, capsys):
    out = tmp_path / 'demo.gif'
    # Four frames across the first revolution (0.8 .. 1.4 s), small.
    assert main(['animate', str(DEMO_BAG), '--out', str(out), '--start', '0.8', '--end',
                 '1.4', '--fps', '5', '--width', '5', '--dpi', '60']) == 0
    captured = capsys.readouterr()
    assert '4/4 frames' in captured.err  # the progress bar
    assert f'{out}: 4 frames' in captured.out
    assert out.stat().st_size > 10_000
    frames = _frames(out)
    assert len(frames) == 4
    assert frames[0].shape == (150, 300, 3)
    for a, b in zip(frames, frames[1:]):
        # The wrist moved between frames: in the 3D panel (left half, below the clock)
        # over 2 % of the pixels change (4 - 20 % measured).
        changed = np.abs(a - b).sum(axis=2) > 60
        assert changed[30:, :150].mean() > 0.02
    from PIL import Image
    with Image.open(out) as im:
        assert im.info['duration'] == 200  # ms a frame: 5 fps of bag time


def test_animate_the_machining_bag_with_the_feed_forward_torques(tmp_path, capsys):
    out = tmp_path / 'wrench.gif'
    assert main(['animate', str(WRENCH_BAG), '--out', str(out), '--start', '1.0',
                 '--end', '1.2', '--fps', '10', '--width', '5', '--dpi', '60', '--quiet',
                 '--torque', 'torque_commands']) == 0
    captured = capsys.readouterr()
    assert captured.err == ''
    assert len(_frames(out)) == 3


def test_frame_times_and_refusals(tmp_path, capsys):
    t = np.linspace(0.0, 2.0, 2001)
    np.testing.assert_allclose(frame_times(t, 0.5, 1.0, 10.0), np.linspace(0.5, 1.0, 6))
    np.testing.assert_allclose(frame_times(t, -1.0, None, 1.0), [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match='--start 1.5 must be before --end 1.0'):
        frame_times(t, 1.5, 1.0, 10.0)
    with pytest.raises(ValueError, match='outside the joint states'):
        frame_times(t, 3.0, 4.0, 10.0)
    with pytest.raises(ValueError, match='--fps must be positive'):
        frame_times(t, 0.0, 1.0, 0.0)
    assert main(['animate', str(DEMO_BAG), '--out', str(tmp_path / 'x.avi')]) == 2
    assert 'must end in .gif or .mp4' in capsys.readouterr().err
    if shutil.which('ffmpeg') is None:
        assert main(['animate', str(DEMO_BAG), '--out', str(tmp_path / 'x.mp4')]) == 2
        assert 'an mp4 needs ffmpeg, which is not on PATH' in capsys.readouterr().err
    assert main(['animate', str(tmp_path / 'none.mcap'), '--out',
                 str(tmp_path / 'x.gif')]) == 2
    assert 'none.mcap: bag file not found' in capsys.readouterr().err


def _share_near(frame, rgba, tol=12):
    """Share of the 3D panel's pixels (the left half) within tol of a level colour."""
    target = np.array([round(255 * c) for c in rgba[:3]])
    panel = frame[:, :frame.shape[1] // 2]
    return float((np.abs(panel - target).max(axis=2) <= tol).mean())


def test_housings_take_the_margin_colours(tmp_path, capsys):
    import math

    from orthowrist_ros.analysis.bagdata import write_model_bag
    from orthowrist_ros.model.geometry import ERROR, LEVEL_COLOURS, OK
    from orthowrist_ros.model.parameters import load_parameters
    from orthowrist_ros.model.path_laws import traj_two

    # The catalogue actuator's reflected inertia on Traj II at R = 0.10 m: ~131 N m, above
    # the 74 N m peak (docs/sizing.md), so both housings turn red; the demo stays green.
    config = ROOT / 'config' / 'catalogue_actuator.yaml'
    bag = tmp_path / 'catalogue.mcap'
    run = write_model_bag(bag, load_parameters(config),
                          [traj_two(0.10, math.radians(45.0), revolutions=1.0)], seed=1)
    assert np.abs(run['tau']).max() > 74.0
    hot, demo = tmp_path / 'hot.gif', tmp_path / 'demo.gif'
    # 0.22 - 0.26 s: both actuators near their peaks (between the zero crossings).
    assert main(['animate', str(bag), '--config', str(config), '--out', str(hot), '--start',
                 '0.22', '--end', '0.26', '--fps', '25', '--quiet']) == 0
    assert main(['animate', str(DEMO_BAG), '--out', str(demo), '--start', '1.0', '--end',
                 '1.1', '--fps', '10', '--quiet']) == 0
    capsys.readouterr()
    # Two housings cover ~0.46 % of the panel (measured); a stray pixel of the palette, <0.03 %.
    assert len(_frames(hot)) == 2
    for frame in _frames(hot):
        assert _share_near(frame, LEVEL_COLOURS[ERROR]) > 3.5e-3
        assert _share_near(frame, LEVEL_COLOURS[OK]) < 1e-3
    for frame in _frames(demo):
        assert _share_near(frame, LEVEL_COLOURS[OK]) > 3.5e-3
        assert _share_near(frame, LEVEL_COLOURS[ERROR]) < 1e-3
