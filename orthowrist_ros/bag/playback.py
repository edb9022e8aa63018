"""Replay timing of a bag, independent of ROS: which messages are due at a given moment.

Bag time runs from the first message's log time plus `start_offset` s; wall time (any monotonic
clock, seconds) maps to it at `rate`. A message is due once its log time is reached. With `loop`
the bag starts again after the last message. Damage found while reading (a truncated or
corrupted bag) is kept in `damage`; the readable part plays.
"""

from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Union

from .reader import BagDamage, BagReader, RawMessage
from ..errors import InputError


def parse_remaps(remaps: Iterable[str]) -> Dict[str, str]:
    """Parse 'from:=to' strings into {from: to}; raises InputError on a malformed entry."""
    out: Dict[str, str] = {}
    for item in remaps:
        if not item:
            continue
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            raise InputError(f"remap {item!r} is not of the form 'from:=to'")
        out[src] = dst
    return out


def parameter_topic(topic: str) -> bool:
    """Whether `topic` carries parameter changes: /parameter_events, a model_parameters."""
    return topic == '/parameter_events' or topic.rsplit('/', 1)[-1] == 'model_parameters'


class Playback:
    """Schedule the messages of one bag against a monotonic clock."""

    def __init__(self, path: Union[str, Path], topics: Optional[Iterable[str]] = None,
                 rate: float = 1.0, start_offset: float = 0.0, loop: bool = False,
                 exclude: Iterable[str] = ()) -> None:
        """
        Prepare to play `path`.

        :param path: the .mcap bag.
        :param topics: bag topic names to play; None or empty = all but the parameter topics
            (parameter_topic), played only when named: the model nodes would take a replayed
            parameter change for a live one (runtime/model_sync.py).
        :param rate: playback speed factor (> 0); 2.0 plays twice as fast.
        :param start_offset: seconds of bag time skipped from the first message.
        :param loop: start again after the last message.
        :param exclude: bag topic names never played.
        :raises BagFormatError: not an MCAP bag. OSError: unreadable file.
        """
        if not rate > 0.0:
            raise InputError(f'rate must be > 0, got {rate}')
        if start_offset < 0.0:
            raise InputError(f'start_offset must be >= 0 s, got {start_offset}')
        self.path = Path(path)
        self.reader = BagReader(self.path)
        self.topics = set(topics) if topics else None
        self.exclude = set(exclude)
        self.rate = float(rate)
        self.start_offset_ns = int(round(start_offset * 1e9))
        self.loop = loop
        self.loops = 0
        self.published: Dict[str, int] = {}
        self.damage: List[BagDamage] = []
        self.finished = False
        self._iter: Optional[Iterator[RawMessage]] = None
        self._pending: Optional[RawMessage] = None
        self._origin_ns: Optional[int] = None
        self._wall0: Optional[float] = None

    def plays(self, topic: str) -> bool:
        """Whether the bag topic `topic` is played (topics, exclude, the parameter topics)."""
        if topic in self.exclude:
            return False
        return topic in self.topics if self.topics is not None else not parameter_topic(topic)

    def _messages(self) -> Iterator[RawMessage]:
        for msg in self.reader.messages():
            topic = msg.channel.topic
            if not self.plays(topic):
                continue
            yield msg
        for item in self.reader.damage:
            if item not in self.damage:
                self.damage.append(item)

    def _next(self) -> Optional[RawMessage]:
        while True:
            if self._iter is None:
                self._iter = self._messages()
            msg = next(self._iter, None)
            if msg is None:
                self._iter = None
                return None
            if self._origin_ns is None:
                self._origin_ns = msg.log_time_ns + self.start_offset_ns
            if msg.log_time_ns >= self._origin_ns:
                return msg

    def start(self, now: float) -> None:
        """Start (or restart) playing at monotonic time `now` (s)."""
        self._wall0 = now
        self._pending = self._next()
        if self._pending is None:
            self.finished = True

    def delay(self, seconds: float) -> None:
        """Move what is left of the schedule `seconds` later (a pause of that long)."""
        if self._wall0 is not None:
            self._wall0 += seconds

    def bag_time_ns(self, now: float) -> Optional[int]:
        """Bag time (ns, the recorded log-time scale) corresponding to `now`, for /clock.

        Never past the next message not yet returned by due(): after a stall of the caller
        the clock does not run ahead of the messages, nor past the bag's last one at its end.
        """
        if self._wall0 is None or self._origin_ns is None:
            return None
        t = self._origin_ns + int((now - self._wall0) * self.rate * 1e9)
        if self._pending is not None and self._pending.log_time_ns < t:
            return self._pending.log_time_ns
        return t

    def due(self, now: float, limit: int = 10000) -> List[RawMessage]:
        """Return the messages due at monotonic time `now` (at most `limit`), in order."""
        out: List[RawMessage] = []
        if self._wall0 is None:
            self.start(now)
        while not self.finished and self._pending is not None and len(out) < limit:
            target = self._wall0 + (self._pending.log_time_ns - self._origin_ns) / (
                self.rate * 1e9)
            if target > now:
                break
            msg = self._pending
            out.append(msg)
            self.published[msg.channel.topic] = self.published.get(msg.channel.topic, 0) + 1
            self._pending = self._next()
            if self._pending is None:
                if self.loop and self.published:
                    self.loops += 1
                    self._origin_ns = None
                    self.start(now)
                else:
                    self.finished = True
        return out

    def next_delay(self, now: float) -> Optional[float]:
        """Seconds until the next message is due (0 if overdue), None when finished."""
        if self.finished or self._pending is None or self._wall0 is None:
            return None if self.finished else 0.0
        target = self._wall0 + (self._pending.log_time_ns - self._origin_ns) / (self.rate * 1e9)
        return max(0.0, target - now)
