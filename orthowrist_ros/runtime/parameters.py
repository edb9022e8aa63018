"""Declare node parameters from spec tables, with descriptors and validation, in one call.

The shared wrist parameters come from `model.parameters.PARAMETERS` (the single declaration of
docs/interface.md's list) and are validated by its pure `parameter_reason` / `set_reason`; a node's
own parameters are `Spec` rows of the same shape (plus string choices). `NodeParameters`
declares both with a ParameterDescriptor each (description, FloatingPointRange or IntegerRange,
read-only where asked) and registers one on-set callback that refuses a bad start value (the
parameter file) or runtime change with the reason, leaving the old value in place, and a
post-set callback that runs, once each, the handlers of the groups the changed specs rebuild.

Values read as attributes, typed by their spec, the way generate_parameter_library's Params
struct reads (`params.input_timeout`; a dotted name nests: `params.workspace.max_tilt`).
"""

from dataclasses import dataclass
from typing import (
    Any, Callable, Dict, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple)

from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..interface import MALFORMED, Refusal
from ..model.parameters import (
    PARAMETERS, ParameterSpec, parameter_reason, set_reason, value_reason, WristParameters)
from .fast_log import logger_of

SHARED_NAMES = frozenset(spec.name for spec in PARAMETERS)


def shared_values(values: Mapping[str, Any]) -> Dict[str, Any]:
    """Return the shared wrist parameters among a node's parameter values (a snapshot)."""
    return {k: v for k, v in values.items() if k in SHARED_NAMES}


def wrist_of(values: Mapping[str, Any], source: str) -> WristParameters:
    """Build the validated WristParameters of a node's values (raises ConfigError).

    source names where the values come from in the error (e.g. 'dynamics_node parameters').
    """
    return WristParameters.from_flat(shared_values(values), source=source)


@dataclass(frozen=True)
class Spec(ParameterSpec):
    """A node's own parameter: ParameterSpec plus allowed string values and read-only.

    The type follows the default: bool, int, float, str, or a list of floats (length None:
    any length). lower/upper bound numbers (and every element of a float list).
    """

    choices: Tuple[str, ...] = ()
    read_only: bool = False


# The group of DIAGNOSTICS_RATE: a node's handler sets its DiagnosticsPublisher's rate.
DIAGNOSTICS = 'diagnostics'

# Every node's /diagnostics rate. 1 Hz as diagnostic_updater's default: the monitors latch the
# worst value between publications, and faster publications (on the one executor thread) add
# late cycles to the 1 kHz pipeline (`orthowrist bench pipeline` measures them).
DIAGNOSTICS_RATE = Spec('diagnostics_rate', 1.0, 'Rate of /diagnostics publication [Hz]',
                        0.1, 100.0, rebuilds=DIAGNOSTICS)

# dynamics_node's sliding window of the RMS torque, whose torque_rms status visualization_node's
# colours follow: one declaration for both. A change rebuilds the nodes' windows.
RMS_WINDOW = Spec('rms_window', 1.0,
                  'Sliding window of the RMS torque checked against the continuous rating [s]',
                  0.01, 3600.0, rebuilds='rms')

# The actuator acceleration bound trajectory_node's plans keep (pre-flight) and dynamics_node
# enforces (it refuses a joint command beyond it): one declaration, so the two agree.
MOTION_BOUNDS = 'motion_bounds'  # the command bounds of a joint command or a move
MAX_JOINT_ACCELERATION = Spec(
    'max_joint_acceleration', 1.0e4,
    'Actuator acceleration bound [rad/s^2]: trajectory_node plans within it (pre-flight), '
    'dynamics_node refuses a joint command beyond it (the default: about what the peak torque '
    "gives the default wrist's smallest inertia, 74 / 7.5e-3)", 1.0, 1.0e5,
    rebuilds=MOTION_BOUNDS)


def _kind(default: Any) -> Parameter.Type:
    if isinstance(default, bool):
        return Parameter.Type.BOOL
    if isinstance(default, int):
        return Parameter.Type.INTEGER
    if isinstance(default, float):
        return Parameter.Type.DOUBLE
    if isinstance(default, str):
        return Parameter.Type.STRING
    if isinstance(default, (list, tuple)):
        if all(isinstance(x, str) for x in default) and default:
            return Parameter.Type.STRING_ARRAY
        return Parameter.Type.DOUBLE_ARRAY
    raise TypeError(f'unsupported parameter default {default!r}')


def spec_reason(spec: ParameterSpec, value: Any) -> Optional[Refusal]:
    """Why `value` is refused for a node's own parameter `spec`, or None."""
    kind = _kind(spec.default)
    name = spec.name
    if kind == Parameter.Type.STRING:
        choices = getattr(spec, 'choices', ())
        if choices and value not in choices:
            return Refusal(f'{name}: {value!r} is not one of {list(choices)}', MALFORMED)
        return None
    if kind == Parameter.Type.BOOL:
        if isinstance(value, bool):
            return None
        return Refusal(f'{name}: expected a bool, got {value!r}', MALFORMED)
    if kind == Parameter.Type.STRING_ARRAY:
        if isinstance(value, str) or not all(isinstance(x, str) for x in value):
            return Refusal(f'{name}: expected a list of strings, got {value!r}', MALFORMED)
        return None
    # An array of any length when the spec says none (length None).
    length = (spec.length if spec.length is not None else len(value)) \
        if kind == Parameter.Type.DOUBLE_ARRAY else None
    return value_reason(name, value, spec.lower, spec.upper, length)


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """Build the ParameterDescriptor for a spec: description, type, range, read-only."""
    kind = _kind(spec.default)
    desc = ParameterDescriptor(description=spec.description, type=kind.value,
                               read_only=bool(getattr(spec, 'read_only', False)))
    if kind == Parameter.Type.DOUBLE and spec.lower is not None and spec.upper is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(spec.lower), to_value=float(spec.upper), step=0.0)]
    elif kind == Parameter.Type.INTEGER and spec.lower is not None and spec.upper is not None:
        desc.integer_range = [IntegerRange(
            from_value=int(spec.lower), to_value=int(spec.upper), step=1)]
    constraints = []
    if kind == Parameter.Type.DOUBLE_ARRAY:
        if spec.length is not None:
            constraints.append(f'{spec.length} values')
        if spec.lower is not None:
            constraints.append(f'each in [{spec.lower}, {spec.upper}]')
    choices = getattr(spec, 'choices', ())
    if choices:
        constraints.append('one of ' + ', '.join(choices))
    desc.additional_constraints = '; '.join(constraints)
    return desc


class ParameterValues(Mapping):
    """Read-only attribute access to a flat mapping of dotted parameter names.

    values.input_timeout is values['input_timeout']; a dotted name nests, values.workspace is
    the group of the names under 'workspace.' and values.workspace.max_tilt its value. A name
    that is neither a value nor a group is an AttributeError naming it. The mapping is held,
    not copied: a NodeParameters' view follows its changes.
    """

    __slots__ = ('_values', '_prefix', '_groups')

    def __init__(self, values: Mapping[str, Any], prefix: str = '',
                 groups: Optional[Dict[str, 'ParameterValues']] = None) -> None:
        """View `values` (names under `prefix`, e.g. 'workspace.'), its `groups` by name."""
        self._values = values
        self._prefix = prefix
        self._groups = groups if groups is not None else _groups_of(values, prefix)

    def __getattr__(self, attr: str) -> Any:
        """Return the value of parameter prefix + attr, or the group of that name."""
        try:
            return self._values[self._prefix + attr]
        except KeyError:
            pass
        group = self._groups.get(attr)
        if group is None:
            raise AttributeError(f'no parameter {self._prefix + attr!r} declared')
        return group

    def __getitem__(self, name: str) -> Any:
        """Return the value of parameter prefix + `name` (the full dotted name at the top)."""
        return self._values[self._prefix + name]

    def __iter__(self) -> Iterator[str]:
        """Iterate the names under the prefix (without it)."""
        n = len(self._prefix)
        return (k[n:] for k in self._values if k.startswith(self._prefix))

    def __len__(self) -> int:
        """Count the names under the prefix."""
        return sum(1 for k in self._values if k.startswith(self._prefix))

    def __dir__(self) -> List[str]:
        """List the attribute names: the values and groups right under the prefix."""
        n = len(self._prefix)
        return sorted({k[n:].split('.')[0] for k in self._values if k.startswith(self._prefix)})

    def __repr__(self) -> str:
        """Show the prefix and the values."""
        return f'ParameterValues({self._prefix!r}, {dict(self)!r})'


class _Group(ParameterValues):
    """A group of NodeParameters: its values also plain attributes, kept by NodeParameters."""


def _groups_of(values: Mapping[str, Any], prefix: str) -> Dict[str, ParameterValues]:
    # The groups right under `prefix`: 'a' of 'a.b' and 'a.c.d', each a view of its names.
    n = len(prefix)
    heads = sorted({k[n:].split('.')[0] for k in values
                    if k.startswith(prefix) and '.' in k[n:]})
    for head in heads:
        if prefix + head in values:
            raise ValueError(f'parameter {prefix + head} is also the group of '
                             f'{prefix + head}.*: a name is a value or a group')
    return {head: ParameterValues(values, f'{prefix}{head}.') for head in heads}


def value_type(spec: ParameterSpec) -> type:
    """Return the Python type of the spec's values (list for arrays): its default's."""
    return {Parameter.Type.BOOL: bool, Parameter.Type.INTEGER: int,
            Parameter.Type.DOUBLE: float, Parameter.Type.STRING: str}.get(
                _kind(spec.default), list)


def typed(spec: ParameterSpec, value: Any) -> Any:
    """Return an accepted `value` as the spec's type: float, int, bool, str, list of them."""
    kind = _kind(spec.default)
    if kind == Parameter.Type.DOUBLE:
        return float(value)
    if kind == Parameter.Type.INTEGER:
        return int(value)
    if kind == Parameter.Type.DOUBLE_ARRAY:
        return [float(x) for x in value]
    if kind == Parameter.Type.STRING_ARRAY:
        return [str(x) for x in value]
    return _plain(value)


Handler = Callable[[], None]


class NodeParameters:
    """The declared parameters of one node and their current (validated, typed) values.

    params.name (params.group.name for a dotted one) or params['dotted.name'] reads a value,
    typed by its spec (value_type); `values` is the flat dict of them. After every accepted
    change the handler of each group the changed specs rebuild (Spec.rebuilds) runs once, in
    the order of the `handlers` table; a group without a handler, or a handler without a
    group, is refused at construction (ValueError), so the table is the node's whole on-change
    code. A handler may raise ValueError to refuse a change it cannot apply (checked
    beforehand via `check`).
    """

    def __init__(self, node: Node, specs: Iterable[ParameterSpec] = (), shared: bool = True,
                 handlers: Optional[Mapping[str, Handler]] = None,
                 check: Optional[Callable[[ParameterValues], Optional[Refusal]]] = None
                 ) -> None:
        """Declare `specs` (and the shared wrist table when `shared`) on `node`.

        handlers: group name -> handler of a change (Spec.rebuilds), the whole table (none:
        no spec may rebuild anything). check(candidate values, a ParameterValues) -> reason
        or None: the node's own cross-parameter rule. Raises rclpy's
        InvalidParameterValueException naming the reason when a start value (from a parameter
        file or override) is refused.
        """
        self.node = node
        self._wrist: Optional[Tuple[tuple, WristParameters]] = None  # (its values, it)
        self.specs: Dict[str, ParameterSpec] = {}
        for spec in (list(PARAMETERS) if shared else []) + list(specs):
            if spec.name in self.specs:
                raise ValueError(f'parameter {spec.name} declared twice')
            self.specs[spec.name] = spec
        self.values: Dict[str, Any] = {name: typed(spec, spec.default)
                                       for name, spec in self.specs.items()}
        for name in self.specs:
            _check_attribute_names(name)
        self._view = ParameterValues(self.values)
        for name, value in self.values.items():
            self._store(name, value)
        self.handlers: Dict[str, Handler] = dict(handlers or {})
        _check_handlers(self.specs.values(), self.handlers)
        self._check = check
        self._starting = True
        # `ros2 param set NODE rate 1000` sends an INTEGER: taken for a double as at start.
        node.add_pre_set_parameters_callback(self._widen_integers)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)
        self._widen_integer_overrides(node)
        declared = node.declare_parameters('', [
            (name, spec.default, descriptor(spec)) for name, spec in self.specs.items()])
        for param in declared:
            self._store(param.name, typed(self.specs[param.name], param.value))
        self._starting = False
        reason = self.reason(self.values)
        if reason:
            # Each start value passed alone; the complete set is checked here.
            from rclpy.exceptions import InvalidParameterValueException
            raise InvalidParameterValueException('parameters', self.values, reason)

    def _widen_integer_overrides(self, node: Node) -> None:
        # `-p duration:=0` or `mass: 1` in a file arrive as INTEGER (or INTEGER_ARRAY); a
        # floating-point parameter takes them as the number they are instead of refusing
        # the type. rclpy keeps the start values in Node._parameter_overrides.
        overrides = getattr(node, '_parameter_overrides', None)
        if not overrides:
            return
        for name, spec in self.specs.items():
            param = overrides.get(name)
            if param is None:
                continue
            kind = _kind(spec.default)
            if kind == Parameter.Type.DOUBLE and param.type_ == Parameter.Type.INTEGER:
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(param.value))
            elif kind == Parameter.Type.DOUBLE_ARRAY \
                    and param.type_ == Parameter.Type.INTEGER_ARRAY:
                overrides[name] = Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                                            [float(x) for x in param.value])

    def _widen_integers(self, params: Sequence[Parameter]) -> List[Parameter]:
        # rclpy's pre-set callback (before its type check): an integer (array) for a
        # floating-point parameter becomes the double (array) of the same number.
        out = []
        for param in params:
            spec = self.specs.get(param.name)
            kind = _kind(spec.default) if spec is not None else None
            if kind == Parameter.Type.DOUBLE and param.type_ == Parameter.Type.INTEGER:
                param = Parameter(param.name, Parameter.Type.DOUBLE, float(param.value))
            elif kind == Parameter.Type.DOUBLE_ARRAY \
                    and param.type_ == Parameter.Type.INTEGER_ARRAY:
                param = Parameter(param.name, Parameter.Type.DOUBLE_ARRAY,
                                  [float(x) for x in param.value])
            out.append(param)
        return out

    def __getitem__(self, name: str) -> Any:
        """Return the current value of parameter `name` (the full dotted name)."""
        return self.values[name]

    def _store(self, name: str, value: Any) -> None:
        # The value in `values` and as a plain attribute (p.name, p.group.name: a dict lookup
        # a level, as a generated Params struct's field), groups made on first use.
        self.values[name] = value
        *parents, leaf = name.split('.')
        holder, prefix = self, ''
        for part in parents:
            prefix += part + '.'
            group = holder.__dict__.get(part)
            if group is None:
                group = holder.__dict__[part] = _Group(self.values, prefix)
            holder = group
        holder.__dict__[leaf] = value

    def __getattr__(self, attr: str) -> Any:
        """Name a parameter no spec declares in the AttributeError (the declared are attributes).

        p.stop_jerk; a dotted name nests: p.friction.viscous.
        """
        view = self.__dict__.get('_view')
        if view is None:
            raise AttributeError(attr)
        return getattr(view, attr)

    def __dir__(self) -> List[str]:
        """List the methods and the parameters (and groups) read as attributes."""
        return sorted(set(super().__dir__()) | set(dir(self._view)))

    def wrist(self) -> WristParameters:
        """Return the shared wrist parameters as a validated WristParameters.

        Built and validated again only when a shared value changed (WristParameters is
        frozen, so the same object is handed out, and a build costs more than the lookup).
        """
        shared = shared_values(self.values)
        key = tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in shared.items())
        cached = self._wrist
        if cached is not None and cached[0] == key:
            return cached[1]
        wrist = wrist_of(shared, f'{self.node.get_name()} parameters')
        self._wrist = (key, wrist)
        return wrist

    def reason(self, values: Mapping[str, Any]) -> Optional[Refusal]:
        """Why a complete candidate set of values is refused (cross-parameter rules)."""
        if SHARED_NAMES & set(values):
            r = set_reason(values)
            if r:
                return r
        return self._check(ParameterValues(values)) if self._check else None

    def rebuilt_by(self, names: Iterable[str]) -> List[str]:
        """Return the groups a change of `names` rebuilds, in the order of the handlers."""
        groups = {g for n in names if n in self.specs for g in self.specs[n].rebuilds}
        return [g for g in self.handlers if g in groups]

    def _value_reason(self, name: str, value: Any) -> Optional[Refusal]:
        spec = self.specs[name]
        if name in SHARED_NAMES:
            return parameter_reason(name, value)
        return spec_reason(spec, value)

    def _validate(self, params: Sequence[Parameter]) -> SetParametersResult:
        candidate = dict(self.values)
        for p in params:
            if p.name not in self.specs:
                continue
            value = _plain(p.value)
            reason = self._value_reason(p.name, value)
            if reason:
                return self._refuse(reason)
            candidate[p.name] = typed(self.specs[p.name], value)
        if not self._starting:
            reason = self.reason(candidate)
            if reason:
                return self._refuse(reason)
        return SetParametersResult(successful=True)

    def _refuse(self, reason: str) -> SetParametersResult:
        logger_of(self.node).error(f'parameter refused: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    def _apply(self, params: Sequence[Parameter]) -> None:
        changed = []
        for p in params:
            if p.name in self.specs:
                self._store(p.name, typed(self.specs[p.name], p.value))
                changed.append(p.name)
        if not changed or self._starting:
            return
        for group in self.rebuilt_by(changed):
            self.handlers[group]()


_OWN = ('node', 'specs', 'values', 'handlers')


def _check_attribute_names(name: str) -> None:
    # A parameter (or group) named as an attribute of the views would read as that attribute.
    parts = name.split('.')
    if hasattr(NodeParameters, parts[0]) or parts[0] in _OWN:
        raise ValueError(f'parameter {name}: {parts[0]} is an attribute of NodeParameters')
    for part in parts:
        if hasattr(ParameterValues, part):
            raise ValueError(f'parameter {name}: {part} is an attribute of ParameterValues')


def _check_handlers(specs: Iterable[ParameterSpec], handlers: Mapping[str, Handler]) -> None:
    # Every group a spec rebuilds has a handler and every handler a group: the table is whole.
    named: Dict[str, str] = {}
    for spec in specs:
        for group in spec.rebuilds:
            named.setdefault(group, spec.name)
    for group, name in named.items():
        if group not in handlers:
            raise ValueError(f'parameter {name} rebuilds {group!r}, which has no handler')
    for group in handlers:
        if group not in named:
            raise ValueError(f'handler {group!r}: no parameter rebuilds it')


def _plain(value: Any) -> Any:
    # rclpy hands arrays back as array.array or numpy; keep plain lists.
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    return [x for x in value]
