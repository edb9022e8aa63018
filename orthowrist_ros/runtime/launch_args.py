"""The node executables' command line (`--help`, start-parameter checks) and their signals.

`--help` / `-h` (before `--ros-args`) prints every parameter a process declares (name, type,
default, range, description: the Spec rows of runtime/parameters.py and the node modules, the
shared wrist table of model/parameters.py) and exits 0 before rclpy starts anything.

Before a node is built, `start_reason` checks the start values that reach it:

- a value of the wrong type (`-p radius:=abc`): rclpy would raise a raw
  InvalidParameterTypeException from inside the node's constructor;
- an unknown parameter: rclpy ignores overrides nobody declares. Only overrides addressed to
  this node are checked: sections and `-p node:name:=value` rules keyed by the node's own
  name (`trajectory_node`, `/left/trajectory_node`, not `/**`: config/wrist.yaml's `/**` and
  `/**/trajectory_node` sections carry parameters that only some nodes declare), and plain
  `-p name:=value` rules of the command line, which go to every node of the process and so
  must be declared by one of them;
- a section or rule keyed by this node's bare name that does not reach it (the process runs
  under a namespace, so `trajectory_node:` no longer names it): a warning, not a refusal.

The parsing mirrors rcl (arguments.c: `--params-file`, `-p`/`--param` inside `--ros-args`
... `--`) and rclpy (node.cpp: a section's name, with a leading '/', as a regular expression
where `/*` is one name part and `/**` any number).
"""

import re
import signal
import sys
import threading
from dataclasses import dataclass
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import yaml

from ..interface import MALFORMED, Refusal
from ..model.parameters import PARAMETERS, ParameterSpec
from .parameters import _kind

# Declared by rclpy on every node (Jazzy): never unknown.
RCLPY_PARAMETERS = (
    ParameterSpec('use_sim_time', False, 'Follow /clock instead of the system clock (rclpy)'),
    ParameterSpec('start_type_description_service', True,
                  'Serve ~/get_type_description (rclpy, read at start)'),
)


@dataclass(frozen=True)
class NodeSpecs:
    """The parameters one node of a process declares: its own Spec rows, the wrist table."""

    name: str
    specs: Tuple[ParameterSpec, ...]
    shared: bool = False

    def all_specs(self) -> List[ParameterSpec]:
        """Spec rows in declaration order: the wrist table (if shared), own rows, rclpy's."""
        return (list(PARAMETERS) if self.shared else []) + list(self.specs) \
            + list(RCLPY_PARAMETERS)


def user_arguments(argv: Sequence[str]) -> List[str]:
    """Return the arguments that are not ROS arguments (`--ros-args ... [--]` removed)."""
    out, inside = [], False
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif inside and arg == '--':
            inside = False
        elif not inside:
            out.append(arg)
    return out


def wants_help(argv: Sequence[str]) -> bool:
    """Whether the user arguments ask for help (`-h` or `--help`)."""
    return any(a in ('-h', '--help') for a in user_arguments(argv)[1:])


def _type_name(spec: ParameterSpec) -> str:
    return {'BOOL': 'bool', 'INTEGER': 'int', 'DOUBLE': 'float', 'STRING': 'string',
            'DOUBLE_ARRAY': 'float[]', 'STRING_ARRAY': 'string[]'}[_kind(spec.default).name]


def _range_text(spec: ParameterSpec) -> str:
    parts = []
    if spec.length is not None:
        parts.append(f'{spec.length} values')
    if spec.lower is not None and spec.upper is not None:
        each = 'each in ' if isinstance(spec.default, (list, tuple)) else ''
        parts.append(f'{each}[{spec.lower:g}, {spec.upper:g}]')
    choices = getattr(spec, 'choices', ())
    if choices:
        parts.append('one of ' + '|'.join(choices))
    if getattr(spec, 'read_only', False):
        parts.append('read-only')
    return ', '.join(parts)


def help_text(executable: str, nodes: Sequence[NodeSpecs], summary: str) -> str:
    """Return the `--help` text: usage, then each node's parameters from its Spec rows."""
    lines = [f'usage: {executable} [-h] [--ros-args [--params-file FILE] '
             '[-p [NODE:]NAME:=VALUE] [-r __ns:=/NAMESPACE] ...]', '', summary, '',
             'Parameters (set in a file `NODE: ros__parameters:` or `/**/NODE:` for any '
             'namespace, or with -p NODE:NAME:=VALUE after the files):']
    shared_listed = False
    for node in nodes:
        lines += ['', f'node {node.name}:']
        rows = list(node.specs) + list(RCLPY_PARAMETERS)
        if node.shared and shared_listed:
            lines.append('  the wrist parameters listed above (config/wrist.yaml), and')
        elif node.shared:
            rows = list(PARAMETERS) + rows
            shared_listed = True
        for spec in rows:
            bounds = _range_text(spec)
            lines.append(f'  {spec.name} ({_type_name(spec)}, default {spec.default!r}'
                         + (f', {bounds}' if bounds else '') + ')')
            lines.append(f'      {spec.description}')
    return '\n'.join(lines)


# --------------------------------------------------------------------------------------------
# The start values as rcl collects them

@dataclass(frozen=True)
class Override:
    """One start value: the section (node name key) it is under, name, value, where from."""

    node: str  # '/**', '/trajectory_node', '/**/trajectory_node', ... (leading '/')
    name: str
    value: Any
    source: str  # '-p RULE' or 'FILE'
    plain_rule: bool = False  # a `-p name:=value` without a node name


def _flatten(tree: Any, prefix: str = '') -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    if not isinstance(tree, dict):
        return out
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else str(key)
        if isinstance(value, dict):
            out.update(_flatten(value, name))
        else:
            out[name] = value
    return out


def _file_sections(tree: Any, prefix: str = '') -> List[Tuple[str, Dict[str, Any]]]:
    # `ns: node: ros__parameters: {...}` names node 'ns/node' (rcl_yaml_param_parser).
    out: List[Tuple[str, Dict[str, Any]]] = []
    if not isinstance(tree, dict):
        return out
    for key, value in tree.items():
        if key == 'ros__parameters':
            out.append(('/' + prefix.strip('/'), _flatten(value)))
        else:
            out += _file_sections(value, f'{prefix}/{str(key).strip("/")}')
    return out


def _rule(rule: str) -> Tuple[Optional[str], str, Any]:
    # rcl's param rule: [node_name:]param_name:=yaml_value
    left, _, text = rule.partition(':=')
    node, _, name = left.rpartition(':')
    try:
        value = yaml.safe_load(text) if text else ''
    except yaml.YAMLError:
        value = text
    return (node or None), name, value


def start_overrides(argv: Sequence[str]) -> List[Override]:
    """Every `--params-file` entry and `-p` rule of the ROS arguments, in command-line order.

    A file that does not read is left to rcl (which refuses it with its own error).
    """
    out: List[Override] = []
    inside = False
    args = list(argv)
    i = 0
    while i < len(args):
        arg = args[i]
        if arg == '--ros-args':
            inside = True
        elif inside and arg == '--':
            inside = False
        elif inside and arg == '--params-file' and i + 1 < len(args):
            i += 1
            try:
                with open(args[i], encoding='utf-8') as f:
                    tree = yaml.safe_load(f)
            except (OSError, yaml.YAMLError):
                tree = None
            for node, values in _file_sections(tree):
                out += [Override(node, k, v, args[i]) for k, v in values.items()]
        elif inside and arg in ('-p', '--param') and i + 1 < len(args):
            i += 1
            node, name, value = _rule(args[i])
            out.append(Override('/' + node.lstrip('/') if node else '/**', name, value,
                                f'-p {args[i]}', plain_rule=node is None))
        i += 1
    return out


def section_matches(section: str, fqn: str) -> bool:
    """Whether a section keyed `section` applies to the node `fqn` (as rclpy matches it)."""
    # rclpy: '/*' -> '(/\w+)', so '/**' -> '(/\w+)*'; the rest matches literally.
    literal = ''.join(c if c == '*' else re.escape(c) for c in section)
    pattern = literal.replace('/*', r'(/\w+)')
    return re.fullmatch(pattern, fqn) is not None


def _value_type_reason(spec: ParameterSpec, value: Any) -> Optional[Refusal]:
    kind = _kind(spec.default).name
    if kind == 'BOOL':
        ok = isinstance(value, bool)
    elif kind == 'INTEGER':
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind == 'DOUBLE':
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    elif kind == 'STRING':
        ok = isinstance(value, str)
    elif kind == 'DOUBLE_ARRAY':
        ok = isinstance(value, list) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)
    else:  # STRING_ARRAY
        ok = isinstance(value, list) and all(isinstance(x, str) for x in value)
    if ok:
        return None
    return Refusal(f'{value!r} is not of type {_type_name(spec)}', MALFORMED)


def start_reason(overrides: Iterable[Override], nodes: Sequence[Tuple[str, NodeSpecs]]
                 ) -> Tuple[Optional[Refusal], List[str]]:
    """(reason to refuse the start or None, warnings) for the nodes (fqn, specs) of a process.

    The reason names the parameter, the node and where the value came from.
    """
    overrides = list(overrides)
    warnings: List[str] = []
    declared_anywhere = set()
    for _, node in nodes:
        declared_anywhere |= {s.name for s in node.all_specs()}
    for fqn, node in nodes:
        specs = {s.name: s for s in node.all_specs()}
        base = '/' + fqn.rsplit('/', 1)[-1]
        final: Dict[str, Override] = {}
        for item in overrides:
            if section_matches(item.node, fqn):
                final[item.name] = item
                if '*' not in item.node and item.name not in specs:
                    return Refusal(
                        f'{fqn}: unknown parameter {item.name!r} (from {item.source}); '
                        f'{node.name} declares no such parameter (--help lists them)',
                        MALFORMED), warnings
            elif item.node == base and fqn != base:
                warnings.append(f'{fqn}: {item.source} sets {item.name!r} for {base}, which is '
                                f'not this node (under a namespace key it /**{base}:)')
        # rcl merges by section in first-appearance order; the type check holds for any value
        # that reaches the node, so checking each one suffices.
        for item in overrides:
            if not section_matches(item.node, fqn) or item.name not in specs:
                continue
            reason = _value_type_reason(specs[item.name], item.value)
            if reason:
                return Refusal(f'{fqn}: parameter {item.name!r}: {reason} (from '
                               f'{item.source})', reason.kind), warnings
    for item in overrides:
        if item.plain_rule and item.name not in declared_anywhere:
            names = ', '.join(n.name for _, n in nodes)
            return Refusal(f'unknown parameter {item.name!r} (from {item.source}): no node of '
                           f'this process ({names}) declares it (--help lists them)',
                           MALFORMED), warnings
    return None, sorted(set(warnings))


def fully_qualified_names(context: Any, names: Sequence[str]) -> List[str]:
    """Return the names the nodes `names` get on `context` after the remapping rules."""
    from rclpy.node import Node
    out = []
    for name in names:
        # rcl applies `-r __ns:=` / `-r name:__node:=` when a node is created: ask it, with a
        # node that starts no service and logs nothing, gone before the real one exists.
        probe = Node(name, context=context, start_parameter_services=False,
                     enable_rosout=False)
        try:
            out.append(probe.get_fully_qualified_name())
        finally:
            probe.destroy_node()
    return out


def check_start(executable: str, context: Any, nodes: Sequence[NodeSpecs],
                argv: Optional[Sequence[str]] = None) -> Optional[Refusal]:
    """Check the start values of a process's nodes; print warnings; return a refusal or None."""
    argv = sys.argv if argv is None else argv
    fqns = fully_qualified_names(context, [n.name for n in nodes])
    reason, warnings = start_reason(start_overrides(argv), list(zip(fqns, nodes)))
    for line in warnings:
        print(f'{executable}: warning: {line}', file=sys.stderr, flush=True)
    return reason


def handle_help(executable: str, nodes: Sequence[NodeSpecs], summary: str,
                argv: Optional[Sequence[str]] = None) -> bool:
    """Print the help and return True when the arguments ask for it."""
    argv = sys.argv if argv is None else argv
    if not wants_help(argv):
        return False
    print(help_text(executable, nodes, summary), flush=True)
    return True


def init_ros(executable: str, args: Optional[Sequence[str]]) -> Optional[int]:
    """rclpy.init with the process's own signal handling; 2 (one line) if rcl refuses argv.

    rcl's argument parser refuses, for one, a `-p` value that is not YAML it can read
    (`-p "remap:=[/a:=/b]"`: a flow sequence whose item holds `:=`); rclpy.init then raises
    RCLError with rcl's source locations. Returns None once initialised.
    """
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerOptions
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as exc:
        return refuse(executable, init_reason(str(exc)))
    return None


def init_reason(text: str) -> str:
    """Return the one line of an rcl argument error (rclpy.init's RCLError text)."""
    line = text.splitlines()[0] if text else 'rcl refused the arguments'
    line = line.replace('failed to initialize rcl: ', '')
    line = re.sub(r'(\. Error: |, at ).*$', '', line)  # rcl's parser state and source lines
    hint = ''
    if re.search(r"-p \S+:=\[[^'\"]*:=", line):
        hint = (" (quote the items of a list that hold ':=' as YAML strings: "
                "-p \"remap:=['/a:=/b']\")")
    return f'the ROS arguments are not understood: {line}{hint}'


def refuse(executable: str, reason: str) -> int:
    """Print the one line of a refused start to stderr; return the exit status 2."""
    print(f'{executable}: refused to start: {reason}', file=sys.stderr, flush=True)
    return 2


def write_override_file(sections: Dict[str, Dict[str, Any]], directory: Optional[str] = None
                        ) -> str:
    """Write `{section: {name: value}}` as a ROS 2 parameter file; return its path.

    For the launch files: given after the user's parameter files, a `/**/NODE` section merges
    into theirs and wins (rcl: within one entry the later value wins), while launch_ros's own
    dict parameters of a process without one node name become `/**`, the first entry, and lose.
    """
    import tempfile
    doc = {key: {'ros__parameters': values} for key, values in sections.items() if values}
    with tempfile.NamedTemporaryFile('w', prefix='orthowrist_launch_', suffix='.yaml',
                                     dir=directory, delete=False) as f:
        yaml.safe_dump(doc, f, default_flow_style=False)
        return f.name


def ignore_interrupts() -> None:
    """Ignore SIGINT and SIGHUP from here on, but where spin_nodes handles them.

    (SIGTERM still ends it.) Ctrl-C on `ros2 launch` reaches every process of the group, and
    launch sends SIGINT again: the second one would raise KeyboardInterrupt inside the
    clean-up; a terminal that closes may send SIGHUP more than once, and a second one would
    end the process before its bag is closed.
    """
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if hasattr(signal, 'SIGHUP'):
            signal.signal(signal.SIGHUP, signal.SIG_IGN)
