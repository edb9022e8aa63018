"""Load a recorded bag into numpy arrays per topic; synthesise model-generated bags.

Reading goes through orthowrist_ros.bag.reader (rosbag2 MCAP, tolerant of a damaged tail) and
decodes CDR with mcap_ros2's dynamic decoder built from each channel's schema text, so no ROS
installation is needed. Topics are matched by their relative name (`joint_states` matches
`/joint_states` and `/wrist/joint_states`). Times are kept as integer nanoseconds (receive time
= MCAP log_time, header stamp = the stamp of the tool setpoint the message derives from) and
offered as float seconds from the first joint state stamp.

`write_model_bag` writes the same topics from a plain numpy simulation of the model along given
trajectories (states = commands + noise), for tests and offline checks of the analyses.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..bag.reader import bag_damage, BagReader
from ..interface import (
    DIAGNOSTICS, JOINT_COMMANDS, JOINT_STATES, LEVEL_NAMES, TOOL_WRENCH, TORQUE_COMMANDS)
from ..model import dynamics as dyn
from ..model import kinematics as kin
from ..model.parameters import WristParameters
from ..errors import InputError, OrthowristError

JOINT_NAMES = kin.JOINT_NAMES
ACTUATOR_NAMES = kin.ACTUATOR_NAMES
TOPIC_TYPES = {
    JOINT_COMMANDS: 'trajectory_msgs/msg/JointTrajectory',
    TORQUE_COMMANDS: 'sensor_msgs/msg/JointState',
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    DIAGNOSTICS.lstrip('/'): 'diagnostic_msgs/msg/DiagnosticArray',
    TOOL_WRENCH: 'geometry_msgs/msg/WrenchStamped',
}
LEVELS = LEVEL_NAMES

PathLike = Union[str, Path]


class BagDataError(OrthowristError, ValueError):
    """A bag that cannot be analysed: names the file and what is missing or wrong."""


@dataclass
class JointSeries:
    """One joint-level topic as arrays, columns in a fixed joint order (NaN where absent).

    log_ns, stamp_ns: (N,) int64 receive time and header stamp [ns]; position [rad], velocity
    [rad/s], third: effort [N m] (JointState) or acceleration [rad/s^2] (JointTrajectory),
    each (N, len(names)).
    """

    topic: str
    names: Tuple[str, ...]
    log_ns: np.ndarray
    stamp_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    third: np.ndarray

    @property
    def count(self) -> int:
        """Number of messages."""
        return int(self.log_ns.size)

    def latency(self) -> np.ndarray:
        """Receive time minus header stamp [s], (N,)."""
        return (self.log_ns - self.stamp_ns).astype(float) * 1e-9

    def select(self, mask: np.ndarray) -> 'JointSeries':
        """Return the messages where `mask` is true."""
        return JointSeries(self.topic, self.names, self.log_ns[mask], self.stamp_ns[mask],
                           self.position[mask], self.velocity[mask], self.third[mask])


@dataclass
class DiagnosticRecord:
    """One status of a /diagnostics message."""

    log_ns: int
    stamp_ns: int
    name: str
    level: int
    message: str
    values: Dict[str, str]


@dataclass
class BagData:
    """The topics of one bag the analyses use, decoded."""

    path: str
    topics: Dict[str, str]  # recorded topic name -> type
    counts: Dict[str, int]
    joint_commands: Optional[JointSeries] = None
    torque_commands: Optional[JointSeries] = None
    joint_states: Optional[JointSeries] = None
    diagnostics: List[DiagnosticRecord] = field(default_factory=list)
    wrench_ns: Optional[np.ndarray] = None
    wrench: Optional[np.ndarray] = None  # (N, 6) force [N], torque [N m] at the tool tip
    # one line per damage: unreadable records or chunks, a file not closed, topics short
    # of what the bag lists or the recorder received (bag.reader.bag_damage)
    damage: List[str] = field(default_factory=list)

    @property
    def t0_ns(self) -> int:
        """Time origin [ns]: the first joint state stamp (else the first command stamp)."""
        for series in (self.joint_states, self.joint_commands, self.torque_commands):
            if series is not None and series.count:
                return int(series.stamp_ns.min())
        return 0

    def seconds(self, ns: np.ndarray) -> np.ndarray:
        """Nanosecond times as float seconds from t0_ns."""
        return (np.asarray(ns, dtype=np.int64) - self.t0_ns).astype(float) * 1e-9

    def require(self, *names: str) -> None:
        """Raise BagDataError naming the bag and every missing or empty topic of `names`."""
        missing = []
        for name in names:
            series = getattr(self, name)
            if series is None or (isinstance(series, JointSeries) and series.count == 0):
                missing.append(name)
        if missing:
            have = ', '.join(f'{t} ({self.counts.get(t, 0)})' for t in sorted(self.topics))
            raise BagDataError(
                f'{self.path}: missing topic{"s" if len(missing) > 1 else ""} '
                f'{", ".join(missing)} (recorded: {have or "no topics"})')


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _match_topics(path: PathLike, topics: Dict[str, str]) -> Dict[str, str]:
    """Relative name -> recorded name for the topics the analyses know."""
    out = {}
    for rel in TOPIC_TYPES:
        hits = [t for t in topics if t == rel or t == f'/{rel}' or t.endswith(f'/{rel}')]
        if len(hits) > 1:
            exact = [t for t in hits if t == f'/{rel}']
            if len(exact) != 1:
                raise BagDataError(f'{path}: topic {rel} is ambiguous: {sorted(hits)}')
            hits = exact
        if hits:
            if topics[hits[0]] != TOPIC_TYPES[rel]:
                raise BagDataError(f'{path}: topic {hits[0]} has type {topics[hits[0]]}, '
                                   f'expected {TOPIC_TYPES[rel]}')
            out[rel] = hits[0]
    return out


def _joint_series(topic: str, names: Sequence[str], rows: List[Tuple]) -> JointSeries:
    n, k = len(rows), len(names)
    log_ns = np.array([r[0] for r in rows], dtype=np.int64)
    stamp_ns = np.array([r[1] for r in rows], dtype=np.int64)
    arrays = [np.full((n, k), np.nan) for _ in range(3)]
    index = {name: i for i, name in enumerate(names)}
    for m, (_, _, msg_names, *fields) in enumerate(rows):
        for f, values in enumerate(fields):
            if len(values) != len(msg_names):
                continue
            for name, value in zip(msg_names, values):
                j = index.get(name)
                if j is not None:
                    arrays[f][m, j] = value
    order = np.argsort(stamp_ns, kind='stable')
    return JointSeries(topic, tuple(names), log_ns[order], stamp_ns[order],
                       arrays[0][order], arrays[1][order], arrays[2][order])


def load_bag(path: PathLike, topics: Optional[Sequence[str]] = None) -> BagData:
    """Decode the analysis topics of one bag (all of TOPIC_TYPES, or only `topics`).

    Raises BagDataError (naming the file) when the file is missing, not a bag or holds no
    messages; missing topics are reported by BagData.require. A damaged bag is read up to its
    damage: BagData.damage says what is missing (the commands exit 1 unless told to accept it).
    """
    from mcap_ros2._dynamic import generate_dynamic

    path = Path(path)
    if not path.is_file():
        raise BagDataError(f'{path}: bag file not found')
    try:
        reader = BagReader(path)
        raw = list(reader.messages())
    except OSError as exc:
        raise BagDataError(f'{path}: cannot read the bag: {exc.strerror or exc}') from None
    except ValueError as exc:
        raise BagDataError(f'{path}: not a readable rosbag2 MCAP file ({exc})') from None
    recorded = {c.topic: c.type_name for c in reader.channels.values()}
    counts: Dict[str, int] = {}
    for m in raw:
        counts[m.channel.topic] = counts.get(m.channel.topic, 0) + 1
    data = BagData(str(path), recorded, counts, damage=bag_damage(reader, counts))
    if not raw:
        raise BagDataError(f'{path}: the bag holds no messages'
                           + (f' ({data.damage[0]})' if data.damage else ''))
    wanted = set(TOPIC_TYPES if topics is None else topics)
    matched = {rel: name for rel, name in _match_topics(path, recorded).items()
               if rel in wanted}
    by_name = {name: rel for rel, name in matched.items()}
    decoders: Dict[int, Any] = {}
    rows: Dict[str, List[Tuple]] = {rel: [] for rel in matched}
    for m in raw:
        rel = by_name.get(m.channel.topic)
        if rel is None:
            continue
        decode = decoders.get(m.channel.id)
        if decode is None:
            try:
                decode = generate_dynamic(m.channel.type_name,
                                          m.channel.definition)[m.channel.type_name]
            except Exception as exc:  # the schema text itself is unusable
                raise BagDataError(f'{path}: cannot decode topic {m.channel.topic} '
                                   f'({m.channel.type_name}): {exc}') from None
            decoders[m.channel.id] = decode
        try:
            msg = decode(m.data)
        except Exception as exc:
            raise BagDataError(f'{path}: message {m.sequence} on {m.channel.topic} does not '
                               f'decode as {m.channel.type_name}: {exc}') from None
        if rel == 'joint_commands':
            if not msg.points:
                continue
            p = msg.points[0]
            rows[rel].append((m.log_time_ns, _stamp_ns(msg.header), list(msg.joint_names),
                              list(p.positions), list(p.velocities), list(p.accelerations)))
        elif rel in ('joint_states', 'torque_commands'):
            rows[rel].append((m.log_time_ns, _stamp_ns(msg.header), list(msg.name),
                              list(msg.position), list(msg.velocity), list(msg.effort)))
        elif rel == 'diagnostics':
            stamp = _stamp_ns(msg.header)
            for s in msg.status:
                level = s.level if isinstance(s.level, int) else int.from_bytes(s.level, 'little')
                data.diagnostics.append(DiagnosticRecord(
                    m.log_time_ns, stamp, s.name, level, s.message,
                    {kv.key: kv.value for kv in s.values}))
        elif rel == 'tool_wrench':
            f, t = msg.wrench.force, msg.wrench.torque
            rows[rel].append((m.log_time_ns, _stamp_ns(msg.header),
                              (f.x, f.y, f.z, t.x, t.y, t.z)))
    for rel in ('joint_commands', 'joint_states'):
        if rel in rows:
            setattr(data, rel, _joint_series(matched[rel], JOINT_NAMES, rows[rel]))
    if 'torque_commands' in rows:
        data.torque_commands = _joint_series(matched['torque_commands'], ACTUATOR_NAMES,
                                             rows['torque_commands'])
    if rows.get('tool_wrench'):
        w = sorted(rows['tool_wrench'], key=lambda r: r[1])
        data.wrench_ns = np.array([r[1] for r in w], dtype=np.int64)
        data.wrench = np.array([r[2] for r in w], dtype=float)
    data.diagnostics.sort(key=lambda d: (d.stamp_ns, d.name))
    return data


# --------------------------------------------------------------------------------------------
# Signal helpers

def segments(t: np.ndarray, gap_factor: float = 3.0) -> List[slice]:
    """Return the contiguous runs of a sampled time axis t (N,) [s].

    The axis is split where a step exceeds gap_factor times the median step.
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return [slice(0, t.size)]
    step = np.diff(t)
    med = float(np.median(step))
    cuts = np.flatnonzero(step > gap_factor * max(med, 1e-12)) + 1
    edges = [0, *cuts.tolist(), t.size]
    return [slice(a, b) for a, b in zip(edges, edges[1:]) if b > a]


def savgol_derivative(x: np.ndarray, t: np.ndarray, window: int = 31,
                      order: int = 3) -> np.ndarray:
    """First time derivative of samples x (N, ...) at times t (N,) [s], Savitzky-Golay.

    A polynomial of `order` is fitted by least squares over `window` samples (odd) centred on
    each sample (at the ends, over the first / last window, evaluated at the sample), assuming
    near-uniform sampling within each contiguous segment (gaps are not differentiated across).
    """
    x = np.asarray(x, dtype=float)
    t = np.asarray(t, dtype=float)
    if window % 2 == 0 or window < order + 2:
        raise InputError(f'Savitzky-Golay window must be odd and > order + 1, got {window}')
    out = np.full_like(x, np.nan)
    for seg in segments(t):
        xs, ts = x[seg], t[seg]
        n = ts.size
        if n < 2:
            continue
        w = min(window, n if n % 2 else n - 1)
        p = min(order, w - 1)
        if w < 3:
            out[seg] = np.gradient(xs, ts, axis=0)
            continue
        dt = float(np.median(np.diff(ts)))
        half = w // 2
        offsets = np.arange(-half, half + 1, dtype=float)
        vander = offsets[:, None] ** np.arange(p + 1)[None, :]
        coef = np.linalg.pinv(vander)  # (p+1, w): polynomial coefficients per sample
        flat = xs.reshape(n, -1)
        res = np.empty_like(flat)
        # Interior: derivative at the centre = coefficient 1 / dt.
        c1 = coef[1] / dt
        for k in range(flat.shape[1]):
            res[half:n - half, k] = np.convolve(flat[:, k], c1[::-1], mode='valid')
        # Ends: evaluate the derivative of the end windows' polynomials.
        dpow = np.arange(1, p + 1)
        for start, positions in ((0, np.arange(half)), (n - w, np.arange(n - half, n))):
            fit = coef @ flat[start:start + w]  # (p+1, k)
            u = positions - start - half
            basis = dpow[None, :] * u[:, None].astype(float) ** (dpow - 1)[None, :]
            res[positions] = basis @ fit[1:] / dt
        out[seg] = res.reshape(xs.shape)
    return out


# --------------------------------------------------------------------------------------------
# Synthesis: a bag of model-generated commands and states

@dataclass(frozen=True)
class SynthNoise:
    """Gaussian noise added to the simulated measurements (standard deviations, SI)."""

    position: float = 1e-6  # [rad]
    velocity: float = 1e-5  # [rad/s]
    effort: float = 1e-4  # [N m]


def model_run(params: WristParameters, trajectories: Sequence[Any], rate: float = 1000.0,
              pause: float = 0.2) -> Dict[str, np.ndarray]:
    """Commanded motion and model torques along trajectories played one after another.

    trajectories: ToolTrajectory objects (each from its own t = 0); between them `pause` [s]
    of no samples. Returns {t [s] (N,), q, qd, qdd (N, 4), tau (N, 2) [N m]}.
    """
    model = dyn.WristModel.from_parameters(params)
    parts = {k: [] for k in ('t', 'q', 'qd', 'qdd')}
    start = 0.0
    for traj in trajectories:
        n = int(math.floor(traj.duration * rate + 1e-9)) + 1
        t = np.arange(n) / rate
        v, vd, vdd = traj.sample(t)
        q, qd, qdd = kin.ik_motion(v, vd, vdd)
        for k, arr in zip(parts, (start + t, q, qd, qdd)):
            parts[k].append(arr)
        start += t[-1] + pause
    out = {k: np.concatenate(v) for k, v in parts.items()}
    out['tau'] = dyn.inverse_dynamics_joints(model, out['q'], out['qd'], out['qdd'])
    return out


def _time_dict(ns: int) -> Dict[str, int]:
    return {'sec': int(ns // 1_000_000_000), 'nanosec': int(ns % 1_000_000_000)}


def write_model_bag(path: PathLike, params: WristParameters, trajectories: Sequence[Any],
                    rate: float = 1000.0, noise: SynthNoise = SynthNoise(), seed: int = 0,
                    start_ns: int = 1_700_000_000_000_000_000,
                    latency_s: Tuple[float, float, float] = (2e-4, 4e-4, 7e-4),
                    diagnostics_rate: float = 10.0,
                    friction: Tuple[float, float, float] = (0.0, 0.0, 0.01)
                    ) -> Dict[str, np.ndarray]:
    """Write joint_commands, torque_commands, joint_states and /diagnostics of a model run.

    The commands are the exact inverse kinematics of the trajectories; the feed-forward torque
    and the delivered effort are the model's inverse dynamics with `params`; joint_states are
    the commands plus Gaussian `noise`. Every stamp is the setpoint time; each topic is
    received latency_s[i] (+ exponential jitter of the same mean / 5) later. Diagnostics at
    `diagnostics_rate` [Hz]: per actuator 'motor_node: actuator_N torque' (WARN above the
    continuous rating, ERROR above the peak) and '... speed' (WARN above nominal, ERROR above
    max speed), from the samples since the previous status. Returns model_run's arrays plus
    the noisy measurements (q_meas, qd_meas, effort_meas) and stamps (stamp_ns). friction =
    (viscous [N m s/rad], Coulomb [N m], tanh speed [rad/s]) of the gears: the delivered effort
    also overcomes f_v q' + f_c tanh(q' / v_s) (the feed-forward does not include it).
    """
    from mcap_ros2._dynamic import serialize_dynamic

    from ..bag import qos
    from ..bag.schema import full_definition
    from ..bag.writer import Rosbag2McapWriter

    run = model_run(params, trajectories, rate)
    rng = np.random.default_rng(seed)
    n = run['t'].size
    q_meas = run['q'] + rng.normal(0.0, noise.position, (n, 4))
    qd_meas = run['qd'] + rng.normal(0.0, noise.velocity, (n, 4))
    effort = np.zeros((n, 4))
    viscous, coulomb, speed = friction
    effort[:, :2] = (run['tau'] + viscous * run['qd'][:, :2]
                     + coulomb * np.tanh(run['qd'][:, :2] / speed)
                     + rng.normal(0.0, noise.effort, (n, 2)))
    stamp_ns = start_ns + np.round(run['t'] * 1e9).astype(np.int64)
    lat_ns = [np.round((lat + rng.exponential(lat / 5.0, n)) * 1e9).astype(np.int64)
              for lat in latency_s]
    act = params.actuators
    profiles = qos.dump_profiles([qos.default_profile('reliable', 'volatile', 10)])
    encoders = {}
    records = []  # (log_ns, topic, payload)
    for i in range(n):
        head = {'stamp': _time_dict(int(stamp_ns[i])), 'frame_id': ''}
        records.append((int(stamp_ns[i] + lat_ns[0][i]), 'joint_commands', {
            'header': head, 'joint_names': list(JOINT_NAMES),
            'points': [{'positions': run['q'][i].tolist(),
                        'velocities': run['qd'][i].tolist(),
                        'accelerations': run['qdd'][i].tolist(), 'effort': [],
                        'time_from_start': {'sec': 0, 'nanosec': 0}}]}))
        records.append((int(stamp_ns[i] + lat_ns[1][i]), 'torque_commands', {
            'header': head, 'name': list(ACTUATOR_NAMES),
            'position': run['q'][i, :2].tolist(), 'velocity': run['qd'][i, :2].tolist(),
            'effort': run['tau'][i].tolist()}))
        records.append((int(stamp_ns[i] + lat_ns[2][i]), 'joint_states', {
            'header': head, 'name': list(JOINT_NAMES), 'position': q_meas[i].tolist(),
            'velocity': qd_meas[i].tolist(), 'effort': effort[i].tolist()}))
    if diagnostics_rate > 0:
        step = max(1, int(round(rate / diagnostics_rate)))
        for end in range(step, n + 1, step):
            sl = slice(end - step, end)
            statuses = []
            for a in range(2):
                tau = float(np.abs(run['tau'][sl, a]).max())
                rms = float(np.sqrt(np.mean(run['tau'][sl, a] ** 2)))
                speed = float(np.abs(run['qd'][sl, a]).max())
                level = 2 if tau > act.max_torque else 1 if rms > act.continuous_torque else 0
                statuses.append(('torque', level, tau, act.max_torque))
                level = (2 if speed > act.max_joint_speed else
                         1 if speed > act.nominal_joint_speed else 0)
                statuses.append(('speed', level, speed, act.max_joint_speed))
            status_msgs = []
            for k, (what, level, value, limit) in enumerate(statuses):
                status_msgs.append({
                    'level': level, 'name': f'motor_node: actuator_{k // 2 + 1} {what}',
                    'message': LEVELS[level], 'hardware_id': 'wrist',
                    'values': [{'key': 'value', 'value': f'{value:.6g}'},
                               {'key': 'limit', 'value': f'{limit:.6g}'},
                               {'key': 'margin', 'value': f'{limit - value:.6g}'}]})
            stamp = int(stamp_ns[end - 1])
            records.append((stamp + int(lat_ns[2][end - 1]), 'diagnostics', {
                'header': {'stamp': _time_dict(stamp), 'frame_id': ''},
                'status': status_msgs}))
    records.sort(key=lambda r: r[0])
    with Rosbag2McapWriter(path) as writer:
        channels = {}
        for rel in ('joint_commands', 'torque_commands', 'joint_states', 'diagnostics'):
            type_name = TOPIC_TYPES[rel]
            channels[rel] = writer.add_topic(f'/{rel}', type_name, profiles)
            encoders[rel] = serialize_dynamic(type_name, full_definition(type_name))[type_name]
        for log_ns, rel, payload in records:
            stamp = payload['header']['stamp']
            writer.write(channels[rel], encoders[rel](payload), log_ns,
                         stamp['sec'] * 1_000_000_000 + stamp['nanosec'])
    run.update({'q_meas': q_meas, 'qd_meas': qd_meas, 'effort_meas': effort,
                'stamp_ns': stamp_ns})
    return run
