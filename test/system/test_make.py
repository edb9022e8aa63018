"""The Makefile's ros-tools stamp and `make demo` with and without ../shared/vendor (make -n)."""

import re
import shutil
import subprocess

from helpers import ROOT


def _plan(target, vendor):
    # What make would run (-n: nothing is run), with the vendor folder given.
    r = subprocess.run(['make', '-n', '-C', str(ROOT), target, f'ROS_TOOLS_VENDOR={vendor}'],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return r.stdout


def _vendor(path, script='echo install\n'):
    path.mkdir()
    (path / 'install-ros-tools.sh').write_text('#!/bin/sh\n' + script)
    (path / 'install-ros-tools.sh').chmod(0o755)
    (path / 'tf2_msgs').mkdir()
    (path / 'tf2_msgs' / 'package.xml').write_text('<package/>\n')
    return path


def _stamp(plan):
    found = re.findall(r'touch \.venv/\.ros-tools-([0-9a-f]+)', plan)
    assert len(found) == 1, plan
    return found[0]


def test_demo_builds_the_vendored_packages_once_when_the_folder_is_there(tmp_path):
    vendor = _vendor(tmp_path / 'vendor')
    plan = _plan('demo', vendor)
    assert f'{vendor}/install-ros-tools.sh .venv' in plan
    assert plan.index('install-ros-tools.sh') < plan.index('bin/wrist_bringup')
    stamp = _stamp(plan)
    # A fresh copy of the same folder (a new session's shared/) is not built again: the
    # stamp is named by the files' contents, not their times.
    copy = tmp_path / 'copy'
    shutil.copytree(vendor, copy)
    assert _stamp(_plan('ros-tools', copy)) == stamp
    # A changed installer, or a changed package, is.
    (copy / 'install-ros-tools.sh').write_text('#!/bin/sh\necho other\n')
    changed = _stamp(_plan('ros-tools', copy))
    (copy / 'tf2_msgs' / 'package.xml').write_text('<package>1</package>\n')
    assert len({stamp, changed, _stamp(_plan('ros-tools', copy))}) == 3


def test_demo_runs_without_the_folder_and_ros_tools_says_why(tmp_path):
    missing = tmp_path / 'none'
    plan = _plan('demo', missing)
    assert 'install-ros-tools.sh' not in plan and 'bin/wrist_bringup' in plan
    # (visualization_node says in one line that /tf is off: test_visualization.py.)
    assert 'no shared/vendor/install-ros-tools.sh beside the repository' in _plan(
        'ros-tools', missing)
