"""`orthowrist bench adaptive`: an unsafe update or no reconvergence is a failure, exit 1.

The bench itself (bench/adaptive.py, minutes of simulation) is replaced by its result, so
that what the command makes of each outcome is checked at once.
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
