"""The `orthowrist` command: model tables, reports, sizing, bags and benchmarks.

A refusal of the package (an OrthowristError: bad input, a missing or unreadable file, a bag
that cannot be read or written) is one line on stderr and exit 2; any other exception is a bug
and propagates with its traceback.
"""

import argparse
import contextlib
import importlib
import sys
from pathlib import Path
from typing import Iterator, List, Optional, TYPE_CHECKING, Union

from ..errors import OrthowristError, OutputError

if TYPE_CHECKING:  # the model is imported when a command needs it
    from ..model.parameters import WristParameters

# Each module registers its own subcommands; a missing optional one is skipped, not fatal.
_COMMAND_MODULES = (
    'orthowrist_ros.cli.model_cmds',
    'orthowrist_ros.cli.bag_cmds',
    'orthowrist_ros.cli.analysis_cmds',
    'orthowrist_ros.cli.bench_cmds',
    'orthowrist_ros.cli.viz_cmds',
)
DEFAULT_CONFIG = 'config/wrist.yaml'


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog='orthowrist',
        description='Orthoglide 5-axis spherical wrist: model tables, bags, reports, benches.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


@contextlib.contextmanager
def writing(path: Union[str, Path]) -> Iterator[None]:
    """Turn an OSError of writing `path` (a file or a directory of plots) into an OutputError."""
    try:
        yield
    except OrthowristError:
        raise
    except OSError as exc:
        raise OutputError(path, exc) from None


def config_parameters(path: Optional[str], default: Optional[str] = None
                      ) -> 'WristParameters':
    """Return the wrist parameters of the file `path` (a ConfigError if it is not a file).

    None: those of the file `default` if it is one, else the built-in defaults.
    """
    from ..model.parameters import ConfigError, default_parameters, load_parameters

    if path is None:
        if default is not None and Path(default).is_file():
            return load_parameters(default)
        return default_parameters()
    if not Path(path).is_file():
        raise ConfigError(f'{path}: config file not found')
    return load_parameters(path)


def main(argv: Optional[List[str]] = None) -> int:
    """Run `orthowrist`; returns the process exit code."""
    from ..runtime.process_exit import release_at_exit

    release_at_exit()  # the bench and the model commands hold ruckig plans
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except OrthowristError as exc:
        print(f'orthowrist: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
