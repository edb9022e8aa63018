"""The simulated wrist as it is, set apart from the model the controller believes (no ROS).

The feed-forward (dynamics_node) and the drive's friction compensation use the shared wrist
parameters and `friction.*`; the plant motor_node simulates is those parameters changed by a
`PlantSpec`: per-body scale factors of the masses and of the inertias about the centres of
mass, a scale of the actuator inertia, a tool payload (a point mass on the tool axis, its
distance from O), the gear's own friction, and the sensors of a real drive (encoder
quantization through the gear, a velocity estimated from the encoder, noise on the reported
effort). The default spec is the model itself with ideal sensors: the simulator then runs the
very model it ran before (`PlantSpec.is_model`, `SensedSimulator` not used).

Frames: the payload sits at d v from O, v = (0, 0, -1) in the terminal's body frame. Units SI,
joint side (after the gear) unless stated.
"""

import math
import random
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence, Tuple

import numpy as np

from .actuators import Friction
from .dynamics import WristModel
from .kinematics import BODY_NAMES
from .simulator import WristSimulator
from ..errors import InputError

Pair = Tuple[float, float]
TERMINAL = BODY_NAMES.index('terminal')
TOOL_AXIS = np.array([0.0, 0.0, -1.0])  # v in the terminal's body frame


@dataclass(frozen=True)
class PlantSpec:
    """How the simulated wrist differs from the model, and its sensors (defaults: none).

    mass_scale, inertia_scale: per body in BODY_NAMES order, factors of the mass (the centre
    of mass kept) and of the inertia about the centre of mass [-]; actuator_inertia_scale: of
    actuators.inertia_at_joint [-]; payload_mass [kg] at payload_distance [m] along the tool
    axis from O; friction: the gear's own (viscous [N m s/rad], Coulomb [N m]), None: the
    compensation model's; encoder_counts: per motor revolution (0: exact positions);
    velocity_filter: time constant [s] of the drive's velocity estimate (the backward
    difference of the encoder positions, low-passed; None: the exact rate); effort_noise:
    standard deviation [N m] of Gaussian noise on the reported effort, from noise_seed.
    """

    mass_scale: Tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    inertia_scale: Tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    actuator_inertia_scale: float = 1.0
    payload_mass: float = 0.0
    payload_distance: float = 0.0
    friction: Optional[Tuple[float, float]] = None
    encoder_counts: int = 0
    velocity_filter: Optional[float] = None
    effort_noise: float = 0.0
    noise_seed: int = 0

    def __post_init__(self) -> None:
        """Refuse values no plant can have, naming the field."""
        for name in ('mass_scale', 'inertia_scale'):
            values = getattr(self, name)
            if len(values) != len(BODY_NAMES) or not all(
                    math.isfinite(x) and x > 0.0 for x in values):
                raise InputError(f'plant {name}: expected {len(BODY_NAMES)} positive factors '
                                 f'({", ".join(BODY_NAMES)}), got {values!r}')
        checks = (('actuator_inertia_scale', self.actuator_inertia_scale, 0.0, False),
                  ('payload_mass', self.payload_mass, 0.0, True),
                  ('payload_distance', self.payload_distance, 0.0, True),
                  ('effort_noise', self.effort_noise, 0.0, True))
        for name, value, low, closed in checks:
            if not (math.isfinite(value) and (value >= low if closed else value > low)):
                raise InputError(f'plant {name}: {value!r} must be finite and '
                                 f'{">=" if closed else ">"} {low:g}')
        if self.friction is not None and not all(
                math.isfinite(x) and x >= 0.0 for x in self.friction):
            raise InputError(f'plant friction: coefficients must be >= 0, got {self.friction}')
        if self.encoder_counts < 0:
            raise InputError(f'plant encoder_counts: {self.encoder_counts} must be >= 0')
        if self.velocity_filter is not None and not (
                math.isfinite(self.velocity_filter) and self.velocity_filter >= 0.0):
            raise InputError(f'plant velocity_filter: {self.velocity_filter!r} must be >= 0')

    @property
    def same_body(self) -> bool:
        """Whether the mechanism is the model's (scales one, no payload)."""
        return (all(x == 1.0 for x in self.mass_scale + self.inertia_scale)
                and self.actuator_inertia_scale == 1.0 and self.payload_mass == 0.0)

    @property
    def ideal_sensors(self) -> bool:
        """Whether the drive reports the exact state and torque."""
        return (self.encoder_counts == 0 and self.velocity_filter is None
                and self.effort_noise == 0.0)

    @property
    def is_model(self) -> bool:
        """Whether the plant is the model with ideal sensors and the model's friction."""
        return self.same_body and self.ideal_sensors and self.friction is None

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> 'PlantSpec':
        """Build from motor_node's `plant.*` parameter values (docs/interface.md)."""
        return cls(
            tuple(float(x) for x in values['plant.mass_scale']),
            tuple(float(x) for x in values['plant.inertia_scale']),
            float(values['plant.actuator_inertia_scale']),
            float(values['plant.payload.mass']), float(values['plant.payload.distance']),
            ((float(values['plant.friction.viscous']), float(values['plant.friction.coulomb']))
             if values['plant.own_friction'] else None),
            int(values['plant.encoder_counts']),
            (float(values['plant.velocity_filter']) if values['plant.velocity_estimate']
             else None),
            float(values['plant.effort_noise']), int(values['plant.noise_seed']))


def plant_model(model: WristModel, spec: PlantSpec) -> WristModel:
    """Return the plant's WristModel: the model's bodies scaled, the payload on the terminal.

    Each body's mass is scaled with its centre of mass kept, its inertia about the centre of
    mass scaled, and the inertia about O rebuilt (parallel axes); the payload adds m_p d v to
    the terminal's first moment and m_p d^2 (1 - v v^T) to its inertia about O.
    """
    if spec.same_body:
        return model
    inertia_o, first, masses = [], [], []
    for b, body in enumerate(model.params.bodies):
        m = body.mass * spec.mass_scale[b]
        c = body.com
        i_o = spec.inertia_scale[b] * body.inertia + m * (c @ c * np.eye(3) - np.outer(c, c))
        h = m * c
        if b == TERMINAL and spec.payload_mass > 0.0:
            cp = spec.payload_distance * TOOL_AXIS
            i_o = i_o + spec.payload_mass * (cp @ cp * np.eye(3) - np.outer(cp, cp))
            h = h + spec.payload_mass * cp
            m = m + spec.payload_mass
        inertia_o.append(i_o)
        first.append(h)
        masses.append(m)
    return WristModel(model.params, np.array(inertia_o), np.array(first), np.array(masses),
                      model.gravity.copy(),
                      model.actuator_inertia * spec.actuator_inertia_scale, model.tool_length)


def plant_friction(compensation: Friction, spec: PlantSpec) -> Friction:
    """Return the gear's true friction: the spec's own, else the compensation model's."""
    if spec.friction is None:
        return compensation
    return Friction(spec.friction[0], spec.friction[1], compensation.smoothing_speed)


class DriveSensor:
    """What a drive reports of the true state: encoder counts, estimated rate, noisy effort.

    `resolution` [rad] at the joint is 2 pi / (encoder_counts x gear_ratio) (0: exact). The
    rate estimate is the backward difference of successive measured positions, low-passed
    with the time constant velocity_filter (exact rates when None). The effort noise is drawn
    once per measurement (random.Random(noise_seed): the same run gives the same noise).
    """

    def __init__(self, spec: PlantSpec, gear_ratio: float) -> None:
        """Set up the sensors of `spec` for a gear of `gear_ratio` [-]."""
        self.spec = spec
        self._gear_ratio = gear_ratio
        self.resolution = (2.0 * math.pi / (spec.encoder_counts * gear_ratio)
                           if spec.encoder_counts else 0.0)
        self._rng = random.Random(spec.noise_seed)
        self.position: Pair = (0.0, 0.0)
        self.velocity: Pair = (0.0, 0.0)
        self.noise: Pair = (0.0, 0.0)
        self._t: Optional[float] = None

    def same_sensors(self, spec: PlantSpec, gear_ratio: float) -> bool:
        """Whether `spec` and `gear_ratio` [-] give these very sensors (kept on a rebuild)."""
        mine = self.spec
        return (self._gear_ratio == gear_ratio and mine.encoder_counts == spec.encoder_counts
                and mine.velocity_filter == spec.velocity_filter
                and mine.effort_noise == spec.effort_noise
                and mine.noise_seed == spec.noise_seed)

    def quantize(self, q: float) -> float:
        """Return the encoder's reading [rad] of a joint angle q [rad] (nearest count)."""
        r = self.resolution
        return q if r == 0.0 else round(q / r) * r

    def reset(self, t: float, q: Pair, qd: Pair) -> None:
        """Start measuring at time t [s] from the state q [rad], qd [rad/s]."""
        self.position = (self.quantize(q[0]), self.quantize(q[1]))
        self.velocity = (float(qd[0]), float(qd[1]))
        self._t = float(t)

    def measure(self, t: float, q: Pair, qd: Pair) -> None:
        """Take a measurement at time t [s] of the true state q [rad], qd [rad/s]."""
        m = (self.quantize(q[0]), self.quantize(q[1]))
        tau_f = self.spec.velocity_filter
        if tau_f is None:
            self.velocity = (float(qd[0]), float(qd[1]))
        elif self._t is not None and t > self._t:
            dt = t - self._t
            alpha = dt / (tau_f + dt)
            v0, v1 = self.velocity
            self.velocity = (v0 + alpha * ((m[0] - self.position[0]) / dt - v0),
                             v1 + alpha * ((m[1] - self.position[1]) / dt - v1))
        self.position = m
        self._t = float(t)
        sd = self.spec.effort_noise
        self.noise = ((self._rng.gauss(0.0, sd), self._rng.gauss(0.0, sd)) if sd > 0.0
                      else (0.0, 0.0))


class SensedSimulator(WristSimulator):
    """A WristSimulator whose position, velocity and torque are what its drives report.

    The physics (and the servo, which runs faster than the encoder's steps matter) use the
    true state, `true_position` and `true_velocity`; `position`, `velocity` and `torque`, which
    the mode machine, the envelope and joint_states read, go through the DriveSensor.
    """

    def __init__(self, *args, sensor: DriveSensor, **kwargs) -> None:
        """Build the simulator (WristSimulator's arguments) measured by `sensor`."""
        self.sensor = sensor
        super().__init__(*args, **kwargs)

    def reset(self, t: float, q: Pair, qd: Pair = (0.0, 0.0)) -> None:
        """Put the wrist at q [rad], qd [rad/s] at time t [s]; the sensor starts there."""
        super().reset(t, q, qd)
        self.sensor.reset(t, (self.q1, self.q2), (self.qd1, self.qd2))

    def advance(self, t_end: float, reference, ext: Optional[Sequence[float]] = None):
        """Integrate to t_end [s] (WristSimulator.advance), then measure."""
        report = super().advance(t_end, reference, ext)
        if report.substeps:
            self.sensor.measure(self.t, (self.q1, self.q2), (self.qd1, self.qd2))
        return report

    @property
    def position(self) -> Pair:
        """Actuator angles as the encoders read them [rad]."""
        return self.sensor.position

    @property
    def velocity(self) -> Pair:
        """Actuator rates as the drives estimate them [rad/s]."""
        return self.sensor.velocity

    @property
    def torque(self) -> Pair:
        """Delivered drive torques as reported, with the effort noise [N m]."""
        n = self.sensor.noise
        return self.tau1 + n[0], self.tau2 + n[1]
