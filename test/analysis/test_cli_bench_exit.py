"""`orthowrist bench adaptive | pipeline`: a failure or a loss is exit 1, never a quiet 0.

The benches themselves (bench/adaptive.py, minutes of simulation; bench/pipeline.py, the ROS
chain) are replaced by their results, so that what the command makes of each outcome is
checked at once.
"""

import pytest

from orthowrist_ros import cli
from orthowrist_ros.bench import adaptive


def _result(**over):
    r = {'tracking_rms_mrad': {'none': [1.0, 1.0], 'learned': [0.1, 0.1]},
         'prediction_error_percent': 2.0, 'nominal_prediction_error_percent': 20.0,
         'payload_step_kg': 0.5, 'payload_step_reconverge_s': 3.0, 'unsafe_updates': 0,
         'applied': 4, 'refused': 2, 'cpu_percent': 5.0, 'excitation_s': 30.0,
         'history': []}
    r.update(over)
    return r


@pytest.mark.parametrize('over, code, text', [
    ({}, 0, 'under 5 % again after 3.0 s'),
    ({'unsafe_updates': 1}, 1, 'unsafe 1'),
    ({'payload_step_reconverge_s': None}, 1, 'not under 5 % again'),
    ({'cpu_percent': None}, 0, 'identifier CPU not measured'),
])
def test_the_exit_code_and_summary_say_what_the_bench_found(monkeypatch, capsys, over, code,
                                                            text):
    monkeypatch.setattr(adaptive, 'bench_adaptive', lambda *a, **k: _result(**over))
    assert cli.main(['bench', 'adaptive']) == code
    assert text in capsys.readouterr().out


@pytest.mark.parametrize('over, code, text', [
    ({}, 0, None),
    ({'lost_total': 3}, 1, '3 message(s) of the chain lost'),
    ({'recorder': {'received': 10, 'written': 8, 'lost': 2, 'error': None}}, 1,
     'the recorder lost 2'),
    ({'recorder': {'received': 10, 'written': 10, 'lost': 0, 'error': 'disk full'}}, 1,
     'the recorder failed: disk full'),
    ({'recorder': {'received': None, 'written': None, 'lost': None, 'error': None}}, 1,
     'the recorder lost an unknown number'),
])
def test_bench_pipeline_fails_on_any_loss(monkeypatch, capsys, over, code, text):
    from orthowrist_ros.bench import pipeline, verdicts
    from orthowrist_ros.cli import bench_cmds

    r = {'lost_total': 0, 'record': True, 'mode': 'single process',
         'recorder': {'received': 10, 'written': 10, 'lost': 0, 'error': None}}
    r.update(over)
    monkeypatch.setattr(pipeline, 'run_pipeline_bench', lambda *a, **k: dict(r))
    monkeypatch.setattr(verdicts, 'sustained', lambda result: (True, ''))
    monkeypatch.setattr(bench_cmds, '_pipeline_lines', lambda result: [])
    assert cli.main(['bench', 'pipeline', '--duration', '1', '--record']) == code
    out = capsys.readouterr().out
    assert (text in out) if text else 'LOSS' not in out
