"""The bench's probe: a raw subscriber of the four pipeline topics, figures online.

`StampProbe` subscribes to tool_setpoint, joint_commands, torque_commands and joint_states
*raw* (serialized CDR, so the probe costs no message conversion) and reads the header stamp,
which every message of the chain copies from its set-point, with the suite's own byte readers
(wire/cdr.py through codec.read_*_data). Everything is computed online in constant
memory (histograms, counters), so the same code serves a 10-minute soak; see pipeline.py for
the definitions of late, missed and lost cycles.
"""

import math
import time
from typing import Callable, Dict, Optional, Tuple

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from ..model.actuators import TrackingError
from ..wire.codec import read_joint_state_data, read_torque_command_data
from ..bag.schema import header_stamp_ns

TOPICS = ('tool_setpoint', 'joint_commands', 'torque_commands', 'joint_states')
_COMPLETE = (1 << len(TOPICS)) - 1
_SETPOINT_BIT = 1
_TORQUE, _STATES = 2, 3  # indices into TOPICS

# Latency histogram: 2 us bins up to 200 ms (the tail beyond is kept as an exact maximum).
_BIN_NS = 2_000
_BINS = 100_000

# Unmatched stamps kept at most (motor timer states, or a run losing messages massively).
_PENDING_LIMIT = 100_000


def _positions(index: int, data: bytes):
    # The first two positions of torque_commands / joint_states (None when unreadable).
    if index == _TORQUE:
        reason, _, values = read_torque_command_data(data)
        return None if reason is not None else values[0:2]
    reason, _, position, _, _ = read_joint_state_data(data)
    return None if reason is not None or len(position) < 2 else tuple(position[0:2])


class Histogram:
    """Latencies [ns] in fixed 2 us bins (constant memory), with an exact maximum."""

    def __init__(self) -> None:
        """Start empty."""
        self.bins = [0] * (_BINS + 1)
        self.count = 0
        self.total = 0
        self.max = 0

    def add(self, ns: int) -> None:
        """Add one latency [ns] (negative values, clock steps, count as 0)."""
        if ns < 0:
            ns = 0
        k = ns // _BIN_NS
        self.bins[k if k < _BINS else _BINS] += 1
        self.count += 1
        self.total += ns
        if ns > self.max:
            self.max = ns

    def percentile(self, p: float) -> float:
        """Return the p-th percentile [ns] (upper edge of its bin, at most the maximum)."""
        if not self.count:
            return math.nan
        rank = max(1, math.ceil(p / 100.0 * self.count))
        acc = 0
        for k, n in enumerate(self.bins):
            acc += n
            if acc >= rank:
                return float(min((k + 1) * _BIN_NS, self.max))
        return float(self.max)

    def summary_ms(self) -> Dict[str, float]:
        """p50, p99, p99.9, max and mean in ms."""
        if not self.count:
            return {k: math.nan for k in ('p50', 'p99', 'p99_9', 'max', 'mean')}
        return {'p50': self.percentile(50) * 1e-6, 'p99': self.percentile(99) * 1e-6,
                'p99_9': self.percentile(99.9) * 1e-6, 'max': self.max * 1e-6,
                'mean': self.total / self.count * 1e-6}


class TopicStats:
    """Count, first/last stamp and arrival of one topic (inside the measured window)."""

    def __init__(self) -> None:
        """Start empty."""
        self.count = 0
        self.first_stamp = self.last_stamp = 0
        self.first_arrival = self.last_arrival = 0
        self.latency = Histogram()

    def add(self, stamp: int, arrival: int) -> None:
        """One message of stamp `stamp` arrived at `arrival` [ns]."""
        if not self.count:
            self.first_stamp, self.first_arrival = stamp, arrival
        self.count += 1
        if stamp > self.last_stamp:
            self.last_stamp = stamp
        self.last_arrival = arrival
        self.latency.add(arrival - stamp)

    def rates(self) -> Tuple[float, float]:
        """(rate from the stamps, rate from the arrivals) [Hz]."""
        if self.count < 2:
            return math.nan, math.nan
        span_s = (self.last_stamp - self.first_stamp) * 1e-9
        arrivals_s = (self.last_arrival - self.first_arrival) * 1e-9
        return ((self.count - 1) / span_s if span_s > 0 else math.nan,
                (self.count - 1) / arrivals_s if arrivals_s > 0 else math.nan)


class StampProbe(Node):
    """Raw subscriber of the pipeline topics: stamps, arrivals, pairing, online stats."""

    def __init__(self, rate_hz: float, **kwargs) -> None:
        """Subscribe raw to the four topics (deep queues: the probe must lose nothing)."""
        super().__init__('bench_probe', **kwargs)
        self.period_ns = int(round(1e9 / rate_hz))
        self.stats = [TopicStats() for _ in TOPICS]
        self.pending: Dict[int, list] = {}  # stamp -> [mask, max latency, cmd, measured]
        self.complete = 0
        self.late = 0
        self.late_by_topic = [0] * len(TOPICS)
        self.missed = 0
        self.gaps = 0
        self.max_gap_ns = 0
        self.out_of_order = 0
        self.unmatched = 0
        self.dropped_pending = 0
        self.window_start = 0  # first stamp counted
        self.freeze: Optional[int] = None  # last set-point stamp counted
        self.outside_window = 0
        self.cpu_ns = 0
        self.tracking = TrackingError()
        self._last_setpoint: Optional[int] = None
        self.episodes: Dict[int, int] = {}  # late episodes: length [cycles] -> count
        self._episode = (None, 0)  # (last late stamp, length) of the episode running
        qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE)
        types = (MultiDOFJointTrajectory, JointTrajectory, JointState, JointState)
        for i, (topic, msg_type) in enumerate(zip(TOPICS, types)):
            self.create_subscription(msg_type, topic, self._callback(i), qos, raw=True)

    def _callback(self, index: int) -> Callable[[bytes], None]:
        bit = 1 << index

        def on_message(data: bytes) -> None:
            arrival = time.time_ns()  # the node clock (system time) without a syscall
            cpu = time.thread_time_ns()
            self._on_message(index, bit, data, arrival)
            self.cpu_ns += time.thread_time_ns() - cpu
        return on_message

    def _on_message(self, index: int, bit: int, data: bytes, arrival: int) -> None:
        stamp = header_stamp_ns(data)
        freeze = self.freeze
        if stamp < self.window_start or (freeze is not None and stamp > freeze):
            self.outside_window += 1
            return
        if index == 0:
            self._setpoint_gap(stamp)
        first = self.stats[0].first_stamp if self.stats[0].count else None
        if index and (first is None or stamp < first):
            # A joint state of the motor's own timer (before the first command).
            self.unmatched += 1
            return
        self.stats[index].add(stamp, arrival)
        latency = arrival - stamp
        entry = self.pending.get(stamp)
        if entry is None:
            entry = self.pending[stamp] = [0, 0, None, None]
            if len(self.pending) > _PENDING_LIMIT:
                self.pending.pop(next(iter(self.pending)))
                self.dropped_pending += 1
        if entry[0] & bit:
            self.unmatched += 1  # a second message of one stamp on one topic
            return
        entry[0] |= bit
        if index and latency > self.period_ns:
            self.late_by_topic[index] += 1
        if index and latency > entry[1]:
            entry[1] = latency
        if index == _TORQUE:
            entry[2] = _positions(index, data)
        elif index == _STATES:
            entry[3] = _positions(index, data)
        if entry[0] == _COMPLETE:
            del self.pending[stamp]
            self.complete += 1
            if entry[1] > self.period_ns:
                self.late += 1
                self._late_cycle(stamp)
            if entry[2] is not None and entry[3] is not None:
                self.tracking.add(entry[2], entry[3])

    def _late_cycle(self, stamp: int) -> None:
        # Late cycles in a row (consecutive stamps) form one episode: a stall and its
        # catch-up, told apart from scattered late cycles.
        last, length = self._episode
        if last is not None and 0 < stamp - last <= 1.5 * self.period_ns:
            self._episode = (stamp, length + 1)
            return
        self._close_episode()
        self._episode = (stamp, 1)

    def _close_episode(self) -> None:
        length = self._episode[1]
        if length:
            self.episodes[length] = self.episodes.get(length, 0) + 1
        self._episode = (None, 0)

    def late_episodes(self) -> dict:
        """Late cycles grouped into runs of consecutive stamps: how long, how many."""
        self._close_episode()
        e = self.episodes
        total = sum(n * k for n, k in e.items())
        return {'count': sum(e.values()), 'longest_cycles': max(e, default=0),
                'isolated': e.get(1, 0),
                'cycles_in_runs_of_10_or_more': sum(n * k for n, k in e.items()
                                                    if n >= 10),
                'cycles': total,
                'runs_of_10_or_more': sum(k for n, k in e.items() if n >= 10)}

    def _setpoint_gap(self, stamp: int) -> None:
        last = self._last_setpoint
        if last is not None:
            gap = stamp - last
            if gap <= 0:
                self.out_of_order += 1
                return
            if gap > 1.5 * self.period_ns:
                self.gaps += 1
                self.missed += int(round(gap / self.period_ns)) - 1
            if gap > self.max_gap_ns:
                self.max_gap_ns = gap
        self._last_setpoint = stamp

    @property
    def last_setpoint_ns(self) -> int:
        """Stamp [ns] of the newest set-point seen (0 before any, or since start_window)."""
        return self._last_setpoint or 0

    def start_window(self) -> None:
        """Forget everything so far; count from the next set-point on."""
        self.window_start = (self._last_setpoint or 0) + 1
        self.stats = [TopicStats() for _ in TOPICS]
        self.pending.clear()
        self.complete = self.late = self.missed = self.gaps = self.max_gap_ns = 0
        self.late_by_topic = [0] * len(TOPICS)
        self.out_of_order = self.unmatched = self.dropped_pending = 0
        self.tracking.reset()
        self._last_setpoint = None
        self.episodes, self._episode = {}, (None, 0)
        self.cpu_ns = 0

    def stop_window(self) -> None:
        """Count nothing stamped after the last set-point seen (then drain the rest)."""
        self.freeze = self._last_setpoint if self._last_setpoint is not None else 0

    def result(self) -> dict:
        """Return the probe's figures (see the module docstring)."""
        sp = self.stats[0]
        lost = {t: 0 for t in TOPICS[1:]}
        never_setpoint = 0
        for mask, *_ in self.pending.values():
            if not mask & _SETPOINT_BIT:
                never_setpoint += 1
                continue
            for i, topic in enumerate(TOPICS[1:], 1):
                if not mask & (1 << i):
                    lost[topic] += 1
        expected = (int(round((sp.last_stamp - sp.first_stamp) / self.period_ns)) + 1
                    if sp.count else 0)
        late_cycles = self.late + self.missed
        rates = {t: s.rates() for t, s in zip(TOPICS, self.stats)}
        return {
            'messages': {t: s.count for t, s in zip(TOPICS, self.stats)},
            'expected_setpoints': expected,
            'span_s': (sp.last_stamp - sp.first_stamp) * 1e-9 if sp.count else 0.0,
            'rate_hz': {t: r[0] for t, r in rates.items()},
            'arrival_rate_hz': {t: r[1] for t, r in rates.items()},
            'cycles': {
                'complete': self.complete, 'late': self.late, 'missed': self.missed,
                'late_or_missed': late_cycles,
                'late_or_missed_percent': (100.0 * late_cycles / expected
                                           if expected else math.nan),
                'late_by_topic': dict(zip(TOPICS[1:], self.late_by_topic[1:])),
                'gaps_over_1_5_periods': self.gaps, 'max_gap_ms': self.max_gap_ns * 1e-6,
                'out_of_order': self.out_of_order,
                'late_episodes': self.late_episodes()},
            'lost': lost,
            'lost_total': sum(lost.values()),
            'unmatched_messages': self.unmatched + never_setpoint,
            'latency_ms': self.stats[_TORQUE].latency.summary_ms(),
            'latency_by_topic_ms': {t: s.latency.summary_ms()
                                    for t, s in zip(TOPICS, self.stats)},
            'tracking_rms_rad': dict(zip(('actuator_1', 'actuator_2'), self.tracking.rms)),
            'tracking_max_rad': dict(zip(('actuator_1', 'actuator_2'), self.tracking.max)),
        }
