"""bench adaptive's chain (bench/adaptive.py): a mismatched plant tracks better after learning."""

import pytest

from orthowrist_ros.bench.adaptive import bench_adaptive, mismatch_spec

pytestmark = pytest.mark.slow


def test_the_learned_feed_forward_tracks_a_mismatched_plant_better_by_a_ratio(tmp_path):
    spec = mismatch_spec()
    assert not spec.is_model and spec.payload_mass == 0.5
    r = bench_adaptive(spec, excitation_s=8.0, payload_step=0.5, after_step_s=4.0,
                       plot=str(tmp_path / 'convergence.png'), revolutions=0.5,
                       task_revolutions=3.0)
    t = r['tracking_rms_mrad']
    for i in range(2):
        # No feed-forward is worst, the oracle best; the learned one well under the nominal.
        assert t['none'][i] > t['nominal'][i] > t['learned'][i] > t['oracle'][i]
        assert t['learned'][i] < t['nominal'][i] / 3.0
        # Traj II's own data pin down what the excitation left loose: closer to the oracle.
        assert t['learned_task'][i] < t['learned'][i]
    assert r['prediction_error_percent'] < r['nominal_prediction_error_percent'] / 3.0
    assert r['unsafe_updates'] == 0 and r['applied'] >= 1
    assert (tmp_path / 'convergence.png').stat().st_size > 1000
