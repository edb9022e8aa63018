"""The `orthowrist` command: model tables, reports, sizing, bags and benchmarks."""

import argparse
import importlib
import sys
from typing import List, Optional

# Each module registers its own subcommands; a missing optional one is skipped, not fatal.
_COMMAND_MODULES = (
    'orthowrist_ros.cli.model_cmds',
    'orthowrist_ros.cli.bag_cmds',
    'orthowrist_ros.cli.analysis_cmds',
    'orthowrist_ros.cli.bench_cmds',
    'orthowrist_ros.cli.viz_cmds',
)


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


def main(argv: Optional[List[str]] = None) -> int:
    """Run `orthowrist`; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError) as exc:
        print(f'orthowrist: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
