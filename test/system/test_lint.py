"""The ament linters' conventions (99 columns, single quotes, pep257 docstrings) hold."""

import subprocess
import sys

from helpers import ROOT

PATHS = [str(ROOT / 'orthowrist_ros'), str(ROOT / 'test'), str(ROOT / 'setup.py')]


def _run(*args):
    return subprocess.run([sys.executable, '-m', *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


def test_flake8():
    # As ament_flake8: pyflakes, pycodestyle at 99 columns, single quotes.
    r = _run('flake8', '--max-line-length', '99', '--select', 'E,W,F,Q000',
             '--extend-ignore', 'E741,W503,W504,E226', *PATHS)
    assert r.returncode == 0, r.stdout + r.stderr


def test_pep257():
    # As ament_pep257: the pep257 convention without the missing-docstring checks.
    r = _run('pydocstyle', '--convention=pep257',
             '--add-ignore=D100,D101,D102,D103,D104,D105,D106,D107,D404', *PATHS)
    assert r.returncode == 0, r.stdout + r.stderr
