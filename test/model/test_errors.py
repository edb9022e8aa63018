"""One error family: every package error is an OrthowristError; the CLI catches that only."""

import ast
import importlib

import pytest

from helpers import ROOT
from orthowrist_ros.cli import main, model_cmds
from orthowrist_ros.errors import BagReadError, InputError, OrthowristError, OutputError

PACKAGE = ROOT / 'orthowrist_ros'

# The builtin base each error keeps, so that `except ValueError` (...) callers keep working.
BUILTIN_BASES = {
    'ConfigError': ValueError, 'LimitError': ValueError, 'WorkspaceError': ValueError,
    'QosFormatError': ValueError, 'DefinitionNotFoundError': LookupError,
    'BagFormatError': ValueError, 'BagWriteError': OSError, 'RealtimeRefused': RuntimeError,
    'BagDataError': ValueError, 'InputError': ValueError, 'BagReadError': OSError,
    'OutputError': OSError, 'TransitionError': RuntimeError,
}


def _public_exceptions():
    # Every public class of the package that derives from BaseException, found in the sources.
    found = {}
    for path in sorted(PACKAGE.rglob('*.py')):
        tree = ast.parse(path.read_text())
        names = [n.name for n in tree.body if isinstance(n, ast.ClassDef)
                 and not n.name.startswith('_') and n.bases]
        if not names:
            continue
        module_name = '.'.join(path.relative_to(ROOT).with_suffix('').parts)
        module = importlib.import_module(module_name.removesuffix('.__init__'))
        for name in names:
            cls = getattr(module, name)
            if isinstance(cls, type) and issubclass(cls, BaseException):
                found[f'{module_name}.{name}'] = cls
    return found


def test_every_public_exception_is_in_the_family_and_keeps_its_builtin_base():
    found = _public_exceptions()
    assert {cls.__name__ for cls in found.values()} >= set(BUILTIN_BASES)
    for where, cls in found.items():
        assert issubclass(cls, OrthowristError), where
        if cls is OrthowristError:
            continue
        builtin = BUILTIN_BASES.get(cls.__name__)
        assert builtin is not None, f'{where}: no builtin base listed for it here'
        assert issubclass(cls, builtin), where


def test_file_errors_name_the_path_and_keep_the_errno():
    err = BagReadError('/no/such.mcap', FileNotFoundError(2, 'No such file or directory'))
    assert isinstance(err, OSError) and err.errno == 2 and err.filename == '/no/such.mcap'
    assert str(err) == '/no/such.mcap: cannot read the bag (No such file or directory)'
    out = OutputError('/ro/x.yaml', PermissionError(13, 'Permission denied'))
    assert str(out) == '/ro/x.yaml: cannot write (Permission denied)' and out.errno == 13


def test_cli_lets_a_bug_through(monkeypatch):
    for exc in (ZeroDivisionError('a bug'), ValueError('a bug'), OSError('a bug')):
        def boom(args, exc=exc):
            raise exc
        monkeypatch.setattr(model_cmds, '_table2', boom)
        with pytest.raises(type(exc), match='a bug'):
            main(['table2'])


def test_cli_family_error_is_one_line_and_exit_2(monkeypatch, capsys):
    def refuse(args):
        raise InputError('--thing must be positive, got -1')
    monkeypatch.setattr(model_cmds, '_table2', refuse)
    assert main(['table2']) == 2
    assert capsys.readouterr().err == 'orthowrist: error: --thing must be positive, got -1\n'


def test_cli_missing_bag_and_unwritable_output(tmp_path, capsys):
    missing = tmp_path / 'none.mcap'
    assert main(['bag', 'info', str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('orthowrist: error: ') and str(missing) in err
    assert err.count('\n') == 1
    assert main(['bag', 'recover', str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err
    blocker = tmp_path / 'file'
    blocker.write_text('')
    assert main(['figures', '--quiet', '--plots', str(blocker / 'plots')]) == 2
    err = capsys.readouterr().err
    assert err.startswith('orthowrist: error: ') and 'cannot write' in err
    assert str(blocker / 'plots') in err


def test_cli_bad_cpu_lists_are_one_line(capsys):
    for cpus, what in (('x', "'x' is not a CPU number"), ('99999', 'CPU [99999] not among')):
        assert main(['bench', 'floor', '--cpus', cpus, '--duration', '0.1']) == 2
        err = capsys.readouterr().err
        assert err.startswith('orthowrist: error: --cpus') and what in err, err


def test_cli_bad_values_that_libraries_would_refuse_are_one_line(tmp_path, capsys):
    bag = ROOT / 'bags' / 'reference_traj2_r015_g45.mcap'
    for flag in ('--width', '--dpi'):
        assert main(['animate', str(bag), '--out', str(tmp_path / 'a.gif'), flag, '0']) == 2
        assert capsys.readouterr().err == (
            f'orthowrist: error: {flag} must be positive and finite, got 0.0\n')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**:\n  ros__parameters: [unclosed\n')
    assert main(['table2', '--config', str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'broken.yaml: not valid YAML' in err
    assert main(['bag', 'recover', str(bag), '-o', str(tmp_path / 'no' / 'x.mcap')]) == 2
    assert capsys.readouterr().err.startswith('orthowrist: error: cannot create bag ')
    with pytest.raises(SystemExit) as info:  # argparse's refusal of a non-positive count
        main(['bench', 'model', '--repeats', '0'])
    assert info.value.code == 2 and '--repeats: must be positive' in capsys.readouterr().err
