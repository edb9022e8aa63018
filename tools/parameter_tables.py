"""Print the parameter lists of docs/interface.md from the code's Spec tables (markdown).

    .venv/bin/python tools/parameter_tables.py > /tmp/tables.md

The shared wrist parameters come from model/parameters.PARAMETERS, each node's own from its
module's NODE_SPECS (the rows its --help prints); test/system/test_docs.py checks that
docs/interface.md holds every list as printed here.
"""

import math
import textwrap

from orthowrist_ros.model.parameters import PARAMETERS
from orthowrist_ros.bringup import wrist_bringup as bringup
from orthowrist_ros.nodes import (
    dynamics_node, identifier_node, ik_node, motor_node, player_node, recorder_node,
    trajectory_node, visualization_node)


def _number(x) -> str:
    if isinstance(x, bool):
        return 'true' if x else 'false'
    if isinstance(x, float):
        if x != 0.0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
            return f'{x:g}'
        deg = math.degrees(x)
        text = f'{x:.10g}'
        if '.' not in text:
            text += '.0'  # a float parameter (ROS types follow the default)
        # Angles given in degrees in the code: say so next to the radians.
        if abs(deg - round(deg)) < 1e-9 and round(deg) in (45, 75, 89) and x < 2.0:
            text += f' ({round(deg)} deg)'
        return text
    return repr(x) if isinstance(x, str) else str(x)


def _default(spec) -> str:
    d = spec.default
    if isinstance(d, (list, tuple)):
        return '[' + ', '.join(_number(x) for x in d) + ']'
    return _number(d)


def _range(spec) -> str:
    choices = getattr(spec, 'choices', ())
    if choices:
        return 'one of ' + ', '.join(choices)
    if isinstance(spec.default, (bool, str)):
        return ''
    if spec.lower is None and spec.upper is None:
        return ''
    text = f'[{_number(spec.lower)}, {_number(spec.upper)}]'
    if spec.length is not None:
        text = f'{spec.length} values, each in {text}'
    return text


def table(specs) -> str:
    """Markdown list (name = default, range: description) of `specs`, 99 columns at most."""
    items = []
    for spec in specs:
        rng = _range(spec)
        head = f'`{spec.name}` = `{_default(spec)}`' + (f', {rng}' if rng else '')
        desc = spec.description
        if getattr(spec, 'read_only', False):
            desc += ' (read-only)'
        items.append(textwrap.fill(f'{head}: {desc}', 99, initial_indent='- ',
                                   subsequent_indent='  ', break_on_hyphens=False,
                                   break_long_words=False))
    return '\n'.join(items)


def main() -> None:
    """Print every table with a heading."""
    print('### Shared wrist parameters\n')
    print(table(PARAMETERS))
    nodes = [(m.NODE_SPECS.name, m.NODE_SPECS.specs)
             for m in (trajectory_node, ik_node, dynamics_node, motor_node)]
    nodes += [('wrist_bringup', bringup.SPECS)]
    nodes += [(m.NODE_SPECS.name, m.NODE_SPECS.specs)
              for m in (recorder_node, player_node, visualization_node, identifier_node)]
    for name, specs in nodes:
        print(f'\n### {name}\n')
        print(table(specs))


if __name__ == '__main__':
    main()
