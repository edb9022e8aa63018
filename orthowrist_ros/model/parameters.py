"""Wrist parameters: declared once (name, default, description, range), validated, loaded.

The table `PARAMETERS` is the single declaration of the shared wrist parameters; the ROS
nodes turn it into ParameterDescriptors and the loader reads `config/*.yaml` files of the form
`/**: ros__parameters: {...}` (nested keys flatten with '.', as ROS 2 does). Validation is a
pure function returning the reason a value is refused, or None.
"""

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .command_envelope import smallest_inertia
from .dynamics_kernel import inertial_model, PointDynamics
from .kinematics import BODY_NAMES
from ..errors import OrthowristError
from ..interface import BEYOND_BOUND, INCONSISTENT, MALFORMED, NON_FINITE, Refusal

Number = Union[int, float]


class ConfigError(OrthowristError, ValueError):
    """A configuration value refused by validation; the message names the parameter."""


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter: SI default, description, closed range [lower, upper], array length.

    `rebuilds` names what a change of the value rebuilds: the groups (one name, or a tuple of
    names) a node registers one handler for; () when the value is read where it is used.
    """

    name: str
    default: Any
    description: str
    lower: Optional[float] = None
    upper: Optional[float] = None
    length: Optional[int] = None  # None: scalar
    rebuilds: Union[str, Tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        """Hold `rebuilds` as a tuple of group names."""
        if isinstance(self.rebuilds, str):
            object.__setattr__(self, 'rebuilds', (self.rebuilds,) if self.rebuilds else ())

    @property
    def is_array(self) -> bool:
        """Whether the parameter is a fixed-length array of floats."""
        return self.length is not None


# Representative inertial values (docs/model.md): ~1 kg bodies, COM offsets of 1-6 cm,
# inertias near 2e-3 kg m^2. Body frames coincide with wrist_base at the zero configuration.
_BODY_DEFAULTS = {
    'proximal_1': (1.10, [0.035, -0.040, 0.020], [2.4e-3, 1.6e-3, 2.0e-3, 0.0, 2.0e-4, 0.0]),
    'proximal_2': (1.10, [0.040, -0.035, 0.020], [1.6e-3, 2.4e-3, 2.0e-3, 0.0, 0.0, 2.0e-4]),
    'terminal': (0.90, [0.000, 0.000, -0.050], [2.2e-3, 2.2e-3, 1.0e-3, 0.0, 0.0, 0.0]),
    'distal': (1.00, [0.030, -0.030, -0.040], [2.0e-3, 2.0e-3, 1.4e-3, 0.0, 0.0, 0.0]),
}


# The group a change of any shared wrist parameter rebuilds (ParameterSpec.rebuilds): the
# nodes' models of the wrist.
WRIST = 'wrist'


def _build_table() -> Tuple[ParameterSpec, ...]:
    specs = [ParameterSpec('gravity', [0.0, 0.0, -9.81],
                           'Gravity in wrist_base [m/s^2]', -50.0, 50.0, 3)]
    for body in BODY_NAMES:
        mass, com, inertia = _BODY_DEFAULTS[body]
        specs += [
            ParameterSpec(f'{body}.mass', mass, f'Mass of {body} [kg]', 0.0, 100.0),
            ParameterSpec(f'{body}.com', com,
                          f'Centre of mass of {body} in its body frame, from O [m]',
                          -1.0, 1.0, 3),
            ParameterSpec(f'{body}.inertia', inertia,
                          f'Inertia of {body} about its COM in its body frame, '
                          '[ixx, iyy, izz, ixy, ixz, iyz] [kg m^2]', -10.0, 10.0, 6),
        ]
    specs += [
        ParameterSpec('actuators.gear_ratio', 80.0, 'Harmonic drive reduction ratio [-]',
                      1.0, 1000.0),
        ParameterSpec('actuators.inertia_at_joint', 0.00262,
                      'Actuator rotor inertia as seen at the joint [kg m^2] (paper reading: '
                      'the printed motor inertia applied at the joint; a reflected reading '
                      'is J_motor N^2)', 0.0, 100.0),
        ParameterSpec('actuators.max_torque', 74.0, 'Peak output torque [N m]', 0.0, 1.0e4),
        ParameterSpec('actuators.continuous_torque', 23.0,
                      'Continuous (RMS) output torque rating [N m]', 0.0, 1.0e4),
        ParameterSpec('actuators.max_motor_speed_rpm', 6500.0,
                      'Maximum motor-side speed [rpm]', 0.0, 1.0e5),
        ParameterSpec('actuators.nominal_motor_speed_rpm', 2500.0,
                      'Nominal motor-side speed [rpm]', 0.0, 1.0e5),
        ParameterSpec('actuators.rated_power', 800.0, 'Rated motor power [W]', 0.0, 1.0e6),
        ParameterSpec('tool.length', 0.15,
                      'Distance from O to the tool tip along v [m]', 0.0, 2.0),
        ParameterSpec('workspace.max_tilt', math.radians(75.0),
                      'Half-angle of the usable cone about -z [rad] (singular circle at pi/2)',
                      0.0, math.radians(89.0)),
    ]
    return tuple(replace(spec, rebuilds=WRIST) for spec in specs)


PARAMETERS: Tuple[ParameterSpec, ...] = _build_table()
SPECS: Dict[str, ParameterSpec] = {spec.name: spec for spec in PARAMETERS}


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def inertia_reason(values: Sequence[float]) -> Optional[Refusal]:
    """Why [ixx, iyy, izz, ixy, ixz, iyz] is not a physical inertia tensor, or None."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in values)
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    eig = np.linalg.eigvalsh(tensor)
    if eig[0] <= 0.0:
        return Refusal(f'is not positive definite (principal moments {eig.tolist()})',
                       INCONSISTENT)
    a, b, c = eig
    slack = 1e-12 * max(c, 1e-30)
    if a + b < c - slack:
        return Refusal(f'breaks the triangle inequality of principal moments '
                       f'({a:.6g} + {b:.6g} < {c:.6g})', INCONSISTENT)
    return None


def value_reason(name: str, value: Any, lower: Optional[float], upper: Optional[float],
                 length: Optional[int]) -> Optional[Refusal]:
    """Why `value` is refused for a number or an array of `length` numbers in [lower, upper].

    `name` names it in the reason; None when it is fine.
    """
    if length is not None:
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
            return Refusal(f'{name}: expected an array of {length} numbers, got {value!r}',
                           MALFORMED)
        if len(value) != length:
            return Refusal(f'{name}: expected {length} values, got {len(value)}', MALFORMED)
        items = list(value)
    else:
        items = [value]
    for i, x in enumerate(items):
        where = f'{name}[{i}]' if length is not None else name
        if not _is_number(x):
            return Refusal(f'{where}: expected a number, got {x!r}', MALFORMED)
        if not math.isfinite(float(x)):
            return Refusal(f'{where}: must be finite, got {x!r}', NON_FINITE)
        if lower is not None and float(x) < lower:
            return Refusal(f'{where}: {x} is below the minimum {lower}', BEYOND_BOUND)
        if upper is not None and float(x) > upper:
            return Refusal(f'{where}: {x} is above the maximum {upper}', BEYOND_BOUND)
    return None


def parameter_reason(name: str, value: Any) -> Optional[Refusal]:
    """Why `value` is refused for parameter `name` (unknown, type, length, range), or None."""
    spec = SPECS.get(name)
    if spec is None:
        return Refusal(f'{name}: unknown parameter', MALFORMED)
    reason = value_reason(name, value, spec.lower, spec.upper, spec.length)
    if reason is not None:
        return reason
    if name.endswith('.mass') and float(value) <= 0.0:
        return Refusal(f'{name}: mass must be positive, got {value}', BEYOND_BOUND)
    if name.endswith('.inertia'):
        reason = inertia_reason(value)
        if reason:
            return Refusal(f'{name}: {reason}', reason.kind)
    return None


def set_reason(flat: Mapping[str, Any]) -> Optional[Refusal]:
    """Why a complete parameter set is inconsistent across parameters, or None."""
    cont = flat.get('actuators.continuous_torque')
    peak = flat.get('actuators.max_torque')
    if cont is not None and peak is not None and float(cont) > float(peak):
        return Refusal(f'actuators.continuous_torque: {cont} exceeds actuators.max_torque '
                       f'{peak}', INCONSISTENT)
    nom = flat.get('actuators.nominal_motor_speed_rpm')
    top = flat.get('actuators.max_motor_speed_rpm')
    if nom is not None and top is not None and float(nom) > float(top):
        return Refusal(f'actuators.nominal_motor_speed_rpm: {nom} exceeds '
                       f'actuators.max_motor_speed_rpm {top}', INCONSISTENT)
    return inertia_floor_reason(flat)


# Smallest eigenvalue of M(q) accepted anywhere in the cone [kg m^2]. The simulated plant steps
# explicitly: a velocity gain kd on an inertia J is stable for kd dt / J < 2, i.e. J > 5e-4 with
# the drive's default kd = 5 N m s/rad at 5 kHz; below it the peak torque (74 N m) would also
# accelerate a joint by > 1.5e5 rad/s^2. Bodies of 1e-6 kg with no actuator inertia gave NaN,
# 1e-300 a zero determinant. The defaults have 7.5e-3, the actuator alone 2.6e-3.
MIN_JOINT_INERTIA = 5e-4
_INERTIA_NAMES = tuple(f'{b}.{k}' for b in BODY_NAMES for k in ('mass', 'com', 'inertia')) + (
    'actuators.inertia_at_joint', 'workspace.max_tilt')


def inertia_floor_reason(flat: Mapping[str, Any]) -> Optional[Refusal]:
    """Why the mass matrix of a complete parameter set is too small to simulate, or None.

    M(q) is at least the actuator inertia at the joint (the bodies add a positive part), so
    `actuators.inertia_at_joint` >= MIN_JOINT_INERTIA suffices; below it the smallest
    eigenvalue of M(q) over a grid of the workspace cone decides. Sets lacking any of the
    inertial names are not judged here (each value was checked alone).
    """
    if any(name not in flat for name in _INERTIA_NAMES):
        return None
    actuator = float(flat['actuators.inertia_at_joint'])
    if actuator >= MIN_JOINT_INERTIA:
        return None
    params = _build(flat, 'inertia check')
    bodies = inertial_model(params.bodies, params.gravity, params.actuators.inertia_at_joint)
    low, q = smallest_inertia(PointDynamics(bodies), params.max_tilt)
    if low >= MIN_JOINT_INERTIA:
        return None
    masses = ', '.join(f'{b}.mass {float(flat[b + ".mass"]):g} kg' for b in BODY_NAMES)
    return Refusal(
        f'actuators.inertia_at_joint: {actuator:g} kg m^2 with these bodies ({masses}) gives '
        f'M(q) a smallest eigenvalue of {low:.3g} kg m^2 at q = {[round(x, 3) for x in q]} '
        f'rad, below the {MIN_JOINT_INERTIA:g} kg m^2 the simulation and the drives need; '
        'raise actuators.inertia_at_joint or the bodies', INCONSISTENT)


def flatten(tree: Mapping[str, Any], prefix: str = '') -> Dict[str, Any]:
    """Flatten nested mappings to dotted names, as ROS 2 does with parameter files."""
    out: Dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def _yaml_problem(exc: Exception) -> str:
    # One line: the problem and where, not the YAML error's quoted excerpt.
    problem, mark = getattr(exc, 'problem', None), getattr(exc, 'problem_mark', None)
    if problem and mark is not None:
        return f'{problem} (line {mark.line + 1}, column {mark.column + 1})'
    return (str(exc).splitlines() or [type(exc).__name__])[0]


def read_ros_parameters(path: Union[str, Path], node: str = '/**') -> Dict[str, Any]:
    """Flat parameters for `node` from a ROS 2 parameter file (wildcard section first)."""
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigError(f'{path}: cannot read the parameter file ({exc.strerror or exc})'
                          ) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML: {_yaml_problem(exc)}') from exc
    if not isinstance(doc, Mapping):
        raise ConfigError(f'{path}: expected a mapping of node names to ros__parameters')
    flat: Dict[str, Any] = {}
    for section in ('/**', node):
        body = doc.get(section)
        if body is None:
            continue
        if not isinstance(body, Mapping) or 'ros__parameters' not in body:
            raise ConfigError(f'{path}: section {section!r} has no ros__parameters')
        flat.update(flatten(body['ros__parameters'] or {}))
    return flat


@dataclass(frozen=True)
class BodyParameters:
    """Inertial parameters of one moving body, in its own body frame (SI)."""

    name: str
    mass: float
    com: np.ndarray  # (3,) [m]
    inertia: np.ndarray  # (3, 3) about the COM [kg m^2]


@dataclass(frozen=True)
class ActuatorParameters:
    """The harmonic drive actuators (both identical), joint-side unless stated."""

    gear_ratio: float
    inertia_at_joint: float
    max_torque: float
    continuous_torque: float
    max_motor_speed_rpm: float
    nominal_motor_speed_rpm: float
    rated_power: float

    @property
    def max_joint_speed(self) -> float:
        """Maximum joint speed [rad/s] (motor-side rpm through the gear)."""
        return self.max_motor_speed_rpm * 2.0 * math.pi / 60.0 / self.gear_ratio

    @property
    def nominal_joint_speed(self) -> float:
        """Nominal joint speed [rad/s]."""
        return self.nominal_motor_speed_rpm * 2.0 * math.pi / 60.0 / self.gear_ratio


@dataclass(frozen=True)
class WristParameters:
    """A validated, constant set of wrist parameters."""

    gravity: np.ndarray
    bodies: Tuple[BodyParameters, ...]
    actuators: ActuatorParameters
    tool_length: float
    max_tilt: float
    source: str = field(default='defaults', compare=False)

    @classmethod
    def from_flat(cls, values: Mapping[str, Any], source: str = 'parameters',
                  strict: bool = True) -> 'WristParameters':
        """Build from dotted names; unspecified ones take their defaults.

        Raises ConfigError naming the parameter, the source and the reason. With strict,
        unknown names under the wrist's own namespaces are refused too.
        """
        flat = {spec.name: spec.default for spec in PARAMETERS}
        for name, value in values.items():
            if name in SPECS:
                flat[name] = value
            elif strict and name.split('.')[0] in (
                    BODY_NAMES + ('actuators', 'tool', 'workspace', 'gravity')):
                raise ConfigError(f'{source}: {name}: unknown parameter')
        for name, value in flat.items():
            reason = parameter_reason(name, value)
            if reason:
                raise ConfigError(f'{source}: {reason}')
        reason = set_reason(flat)
        if reason:
            raise ConfigError(f'{source}: {reason}')
        return _build(flat, source)

    def to_flat(self) -> Dict[str, Any]:
        """Dotted-name parameter values (lists for arrays), the inverse of from_flat."""
        flat: Dict[str, Any] = {'gravity': self.gravity.tolist()}
        for b in self.bodies:
            i = b.inertia
            flat[f'{b.name}.mass'] = b.mass
            flat[f'{b.name}.com'] = b.com.tolist()
            flat[f'{b.name}.inertia'] = [
                float(x) for x in (i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2])]
        for key in ActuatorParameters.__dataclass_fields__:
            flat[f'actuators.{key}'] = getattr(self.actuators, key)
        flat['tool.length'] = self.tool_length
        flat['workspace.max_tilt'] = self.max_tilt
        return flat


def _build(flat: Mapping[str, Any], source: str) -> WristParameters:
    # A complete flat set of checked values as WristParameters (validation is the caller's).
    bodies = []
    for body in BODY_NAMES:
        ixx, iyy, izz, ixy, ixz, iyz = (float(x) for x in flat[f'{body}.inertia'])
        bodies.append(BodyParameters(
            body, float(flat[f'{body}.mass']), np.array(flat[f'{body}.com'], dtype=float),
            np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])))
    act = ActuatorParameters(**{
        key: float(flat[f'actuators.{key}']) for key in ActuatorParameters.__dataclass_fields__})
    return WristParameters(np.array(flat['gravity'], dtype=float), tuple(bodies), act,
                           float(flat['tool.length']), float(flat['workspace.max_tilt']),
                           source)


def default_parameters() -> WristParameters:
    """Return the representative defaults (the same values as config/wrist.yaml)."""
    return WristParameters.from_flat({}, source='defaults')


def load_parameters(path: Union[str, Path], node: str = '/**') -> WristParameters:
    """Load and validate wrist parameters from a ROS 2 parameter file."""
    return WristParameters.from_flat(read_ros_parameters(path, node), source=str(path),
                                     strict=True)


def nest(flat: Mapping[str, Any]) -> Dict[str, Any]:
    """Nested mapping from dotted names (the inverse of flatten)."""
    out: Dict[str, Any] = {}
    for name, value in flat.items():
        node = out
        *parents, leaf = name.split('.')
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def dump_parameters(params: WristParameters, header: str = '') -> str:
    """YAML text of a `/**: ros__parameters:` file holding `params`."""
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    # Arrays on one line, mappings as blocks: the way ROS 2 parameter files are written.
    _Dumper.add_representer(list, lambda d, data: d.represent_sequence(
        'tag:yaml.org,2002:seq', data, flow_style=True))
    body = yaml.dump({'/**': {'ros__parameters': nest(params.to_flat())}}, Dumper=_Dumper,
                     sort_keys=False, default_flow_style=False, width=99)
    lines = [f'# {line}' if line else '#' for line in header.splitlines()]
    return '\n'.join(lines + [body]) if lines else body


def reasons(values: Mapping[str, Any]) -> List[Refusal]:
    """Every reason a flat parameter mapping is refused (empty when it is valid)."""
    out = [r for name, value in values.items() if (r := parameter_reason(name, value))]
    if not out:
        full = {spec.name: spec.default for spec in PARAMETERS}
        full.update(values)
        r = set_reason(full)
        if r:
            out.append(r)
    return out
