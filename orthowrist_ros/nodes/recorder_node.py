"""recorder_node: record every topic of the graph as raw CDR into a rosbag2 MCAP file.

Topics are discovered every `discovery_period` s (so topics appearing later are recorded too),
subscribed with raw=True and a QoS compatible with all their publishers, and written with
log_time = receive time (node clock, ns) and publish_time = header stamp (or receive time).
The callbacks only queue the messages: a writer thread (Rosbag2McapWriter with `background`)
adds them to the bag, and closes, writes and fsyncs the open chunk every `flush_interval` s,
which bounds what a kill -9 loses (that, the queue of the last `POLL_S` s and one chunk).
A write error in the thread (a full disk, a file size limit, the file or its directory
removed) stops the recording at the next message or tick (<= 0.1 s): the bag keeps what was in
it then, `written` counts exactly that, the rest of what was received is `lost`, and an ERROR
status names the error and the file. Counts received and written per topic are logged on
close, published on /diagnostics and stored in the bag's rosbag2 custom_data
(`orthowrist.received`).

The bag file is created with O_EXCL, never written over: the default name carries the
namespace and the time to the microsecond (orthowrist[_NS]_YYYYmmdd_HHMMSS_ffffff.mcap) and
takes a suffix _1, _2, ... if that exists; a given `output` that exists is refused. In a
namespace the recorder records that namespace's topics and the global ones (GLOBAL_TOPICS),
not other wrists' (`all_namespaces` records every namespace).
"""

import datetime
import errno
import json
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional

from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

from orthowrist_ros.bag import qos as qos_yaml
from orthowrist_ros.bag.schema import (DefinitionNotFoundError, has_header_first,
                                       header_stamp_ns, message_class)
from orthowrist_ros.bag.writer import BagWriteError, Rosbag2McapWriter
from orthowrist_ros.runtime.launch_args import NodeSpecs
from orthowrist_ros.runtime.fast_log import FastLogger
from orthowrist_ros.runtime.log_throttle import LogThrottle
from orthowrist_ros.runtime.spin import run_until_done
from orthowrist_ros.runtime.parameters import NodeParameters, Spec


# Messages taken per subscription callback before the executor runs other callbacks.
_DRAIN = 2000
# Messages the writer thread's queue holds (about 25 s of the 1 kHz pipeline's four topics).
WRITE_QUEUE = 100_000
# Seconds close() waits for the writer thread before reporting it stuck.
CLOSE_TIMEOUT = 10.0
# Topics outside every wrist's namespace that a namespaced recorder records too.
GLOBAL_TOPICS = ('/diagnostics', '/clock', '/tf', '/tf_static', '/rosout', '/parameter_events')
# Suffixes a default bag name tries (_1, _2, ...) when the name exists.
NAME_TRIES = 1000


def default_bag_name(namespace: str, now: datetime.datetime, suffix: int = 0) -> str:
    """Return orthowrist[_NS]_YYYYmmdd_HHMMSS_ffffff[_SUFFIX].mcap for a node namespace.

    The namespace's parts are joined by '_' ('/left' -> 'left', '/a/b' -> 'a_b').
    """
    parts = ['orthowrist'] + [p for p in namespace.split('/') if p]
    parts.append(now.strftime('%Y%m%d_%H%M%S_%f'))
    if suffix:
        parts.append(str(suffix))
    return '_'.join(parts) + '.mcap'


def subscription_qos(offered: List[QoSProfile], depth: int) -> QoSProfile:
    """Return QoS matching every offered profile: reliable/transient_local only if all offer it."""
    reliable = bool(offered) and all(
        q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


SPECS = (
    Spec('output_dir', 'bags', 'directory of the bag file, created if missing', read_only=True),
    Spec('output', '', "bag file name, refused if it exists; '' = "
         'orthowrist[_NS]_YYYYmmdd_HHMMSS_ffffff.mcap (namespace, local time; _1, _2, ... '
         'if it exists)', read_only=True),
    Spec('discovery_period', 0.25, 'seconds between two looks for new topics', 0.01, 60.0,
         read_only=True),
    Spec('flush_interval', 0.5, 'seconds after which the open chunk is written and fsynced '
         '(bounds the loss of a crash)', 0.0, 10.0, read_only=True),
    Spec('chunk_size', 1024 * 1024, 'uncompressed chunk size in bytes', 1024, 1 << 30,
         read_only=True),
    Spec('compression', 'zstd', 'chunk compression', choices=('zstd', 'lz4', 'none'),
         read_only=True),
    Spec('queue_depth', 1000, 'subscription history depth (messages) per topic', 1, 1_000_000,
         read_only=True),
    Spec('topics', [''], 'topics to record (relative names resolve in the namespace); '
         'empty = all', read_only=True),
    Spec('exclude', [''], 'topics never recorded', read_only=True),
    Spec('include_hidden', False, 'also record hidden topics (a name part starting with _)',
         read_only=True),
    Spec('all_namespaces', False, "in a namespace, also record other namespaces' topics "
         '(else only its own and the global ones: ' + ', '.join(GLOBAL_TOPICS) + ')',
         read_only=True),
)
# What `recorder_node --help` prints and the start check knows (launch_args).
NODE_SPECS = NodeSpecs('recorder', SPECS)


class RecorderNode(Node):
    """Node `recorder`: records the graph's topics into `<output_dir>/<output>`."""

    def __init__(self, **kwargs: Any) -> None:
        """
        Declare the parameters, create the bag and start discovering topics.

        :param kwargs: forwarded to rclpy.node.Node (context, namespace, parameter_overrides).
        :raises BagWriteError: the output file cannot be created (the message names it).
        """
        super().__init__('recorder', **kwargs)
        self._log = LogThrottle(FastLogger(self.get_logger(), skip=1), 5.0)
        self.params = p = NodeParameters(self, SPECS, shared=False)  # all read-only
        output_dir, output = p.output_dir, p.output
        self.discovery_period = p.discovery_period
        flush_interval, chunk_size = p.flush_interval, p.chunk_size
        self.compression = p.compression
        self.queue_depth = p.queue_depth
        topics, exclude = p.topics, p.exclude
        self.include_hidden = p.include_hidden
        self.all_namespaces = p.all_namespaces
        self.topics = {self.resolve_topic_name(t) for t in topics if t}
        self.exclude = {self.resolve_topic_name(t) for t in exclude if t}

        directory = Path(output_dir)
        first = directory / (output or default_bag_name(self.get_namespace(), self._now()))
        try:
            directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagWriteError(exc.errno, f'cannot create bag directory {directory} '
                                           f'for {first}: {exc.strerror}') from None
        self.path, self.writer = self._create(directory, output, first, dict(
            chunk_size=chunk_size, flush_interval=flush_interval, compression=self.compression,
            background=True, queue_size=WRITE_QUEUE, close_timeout=CLOSE_TIMEOUT,
            exclusive=True))
        self.received: Dict[str, int] = {}
        # The first header stamp per topic: against the source's first (trajectory_node's
        # `first_stamp_ns`), what the recording missed before its subscription matched.
        self.first_stamp_ns: Dict[str, int] = {}
        self.unrecordable: Dict[str, str] = {}
        self.failed: Optional[BaseException] = None
        self._closed_logged = False
        self._recorded: Dict[str, Any] = {}
        self._clock = self.get_clock()
        self._now_ns = self._clock_now_ns()
        self.get_logger().info(f'recording to {self.path}')

        self._diag_pub = None
        try:
            from diagnostic_msgs.msg import DiagnosticArray
            self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        except ImportError:
            pass
        self.create_timer(self.discovery_period, self.discover)
        self.create_timer(max(min(flush_interval / 2.0, 0.1), 0.01), self._tick)
        self.add_post_set_parameters_callback(lambda _: self._refresh_clock())
        self.create_timer(1.0, self.publish_diagnostics)
        self.discover()

    @staticmethod
    def _now() -> datetime.datetime:
        return datetime.datetime.now()

    def _create(self, directory: Path, output: str, first: Path, options: Dict[str, Any]):
        """Create the bag exclusively: `first`, or for a default name the next free suffix."""
        path = first
        for suffix in range(1, NAME_TRIES + 1):
            try:
                return path, Rosbag2McapWriter(path, **options)
            except BagWriteError as exc:
                if exc.errno != errno.EEXIST:
                    raise
                if output:
                    raise BagWriteError(errno.EEXIST, f'bag {path} exists: the recorder never '
                                        'writes over a bag (remove it, or give another '
                                        "output; '' picks a new name)", str(path)) from None
            path = directory / (first.stem + f'_{suffix}' + first.suffix)
        raise BagWriteError(errno.EEXIST, f'bag {first} and its suffixes _1 to '
                            f'_{NAME_TRIES} exist', str(first))

    # -- discovery ----------------------------------------------------------------------------
    def _wanted(self, name: str) -> bool:
        if name in self.exclude or name in self._recorded or name in self.unrecordable:
            return False
        if self.topics:
            return name in self.topics
        namespace = self.get_namespace()
        if not self.all_namespaces and namespace != '/' and name not in GLOBAL_TOPICS \
                and not name.startswith(namespace + '/'):
            return False  # another wrist's
        return self.include_hidden or not any(part.startswith('_') for part in name.split('/'))

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and is not recorded yet."""
        if self.failed is not None:
            return
        for name, types in self.get_topic_names_and_types():
            if not self._wanted(name):
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue
            type_name = types[0]
            if len(types) > 1:
                self.get_logger().warn(f'{name} has types {types}; recording {type_name}')
            try:
                self._subscribe(name, type_name, [i.qos_profile for i in infos])
            except (DefinitionNotFoundError, ImportError, AttributeError, ValueError) as exc:
                self.unrecordable[name] = f'{type_name}: {exc}'
                self.get_logger().error(f'cannot record {name}: {self.unrecordable[name]}')
            except BagWriteError as exc:
                self._fail(exc)
                return

    def _subscribe(self, name: str, type_name: str, offered: List[QoSProfile]) -> None:
        msg_type = message_class(type_name)
        profiles = qos_yaml.dump_profiles([qos_yaml.profile_from_rclpy(q) for q in offered])
        channel = self.writer.add_topic(name, type_name, profiles)
        self.received[name] = 0
        header = has_header_first(type_name)
        holder: List[Any] = []
        sub = self.create_subscription(
            msg_type, name, self._callback(name, channel, header, holder),
            subscription_qos(offered, self.queue_depth), raw=True)
        holder.append(sub)
        self._recorded[name] = sub
        self.get_logger().info(f'recording {name} [{type_name}]')

    def _callback(self, name: str, channel: int, header: bool, holder: List[Any]):
        """Write the message, then take whatever else is queued on the topic.

        Up to `_DRAIN` messages are taken: one executor wake-up per burst instead of per
        message.
        """
        writer, received, first = self.writer, self.received, self.first_stamp_ns

        def record(data: bytes) -> bool:
            received[name] += 1
            if self.failed is not None:
                return False
            stamp = header_stamp_ns(data) if header else None
            if name not in first and stamp is not None:
                first[name] = stamp
            try:
                # a stamp before 1970 (sec < 0) is not an MCAP time: the receive time then
                if not writer.write(channel, data, self._now_ns(),
                                    stamp if stamp is not None and stamp > 0 else None):
                    self._log.warning('queue', f'write queue full ({writer.queue_size} '
                                      'messages): dropping messages')
            except BagWriteError as exc:
                self._fail(exc)
                return False
            return True

        def on_message(data: bytes) -> None:
            if not record(data) or not holder:
                return
            sub = holder[0]
            handle, msg_type = sub.handle, sub.msg_type
            for _ in range(_DRAIN):
                with handle:
                    taken = handle.take_message(msg_type, True)
                if taken is None or not record(taken[0]):
                    return

        return on_message

    def _clock_now_ns(self):
        """Return the receive-time function: time.time_ns unless ROS time (sim time) is on."""
        clock = self._clock
        if clock.clock_type == ClockType.ROS_TIME and not clock.ros_time_is_active:
            # what the ROS clock returns then (the system clock), without its Time objects
            return time.time_ns
        return lambda: clock.now().nanoseconds

    def _refresh_clock(self) -> None:
        self._now_ns = self._clock_now_ns()

    def _tick(self) -> None:
        # (use_sim_time changes reach _now_ns through the post-set-parameters callback)
        # also how a failure of the writer thread reaches the node when no message arrives
        if self.failed is None:
            try:
                self.writer.tick()
            except BagWriteError as exc:
                self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        """Stop recording: drop the subscriptions, end the writer, report ERROR with the counts."""
        if self.failed is None:
            self.failed = exc
            for sub in self._recorded.values():
                self.destroy_subscription(sub)
            self._recorded.clear()
            try:
                # after a write error this only waits for the thread to end (its counts are
                # then what the file holds) and closes the file
                self.writer.close()
            except BagWriteError:
                pass
            s = self.summary()
            self.get_logger().error(
                f"recording stopped: {exc}; {s['written']} of {s['received']} received "
                f"messages are in {self.path}, {s['lost']} lost")
            self.publish_diagnostics()

    # -- reporting ----------------------------------------------------------------------------
    def summary(self) -> dict:
        """Count per topic: {path, topics: {name: {type, received, written}}, lost, error}.

        Also `queued` (handed to the writer thread, not written yet), `dropped` (the queue was
        full; part of `lost`) and `first_stamp_ns`: the first header stamp received per topic
        (those with one).
        """
        writer = self.writer
        # while the thread runs, what it took is not lost; once it ended, what it did not write
        running, accepted = writer.running, writer.accepted
        written = writer.counts()
        topics = {
            name: {'type': rec.type_name, 'received': self.received.get(name, 0),
                   'written': written.get(name, 0)}
            for name, rec in writer.topics.items()
        }
        received = sum(t['received'] for t in topics.values())
        total = sum(t['written'] for t in topics.values())
        kept = accepted if running else total
        return {
            'path': str(self.path), 'topics': topics,
            'received': received, 'written': total,
            'queued': max(accepted - total, 0) if running else 0,
            'dropped': writer.dropped,
            'lost': received - kept,
            'unrecordable': dict(self.unrecordable),
            'first_stamp_ns': dict(self.first_stamp_ns),
            'error': str(self.failed) if self.failed else None,
        }

    def publish_diagnostics(self) -> None:
        """Publish one /diagnostics status `<node>: bag` with the counts (bag_status)."""
        if self._diag_pub is None:
            return
        from diagnostic_msgs.msg import DiagnosticArray
        msg = DiagnosticArray(status=[self.bag_status()])
        msg.header.stamp = self._clock.now().to_msg()
        self._diag_pub.publish(msg)

    def bag_status(self):
        """Return the DiagnosticStatus of the recording: `<node>: bag`, the bag path its id.

        `<node>`: the node's full name without the leading '/' as the other nodes' statuses
        (diagnostics.diagnostic_prefix): `recorder: bag`, `left/recorder: bag` in a namespace.
        """
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        s = self.summary()
        missing = s['unrecordable']  # wanted, never subscribed: not in the bag
        level = DiagnosticStatus.ERROR if s['error'] or s['lost'] else \
            DiagnosticStatus.WARN if missing else DiagnosticStatus.OK
        message = s['error'] or f"{s['written']} messages on {len(s['topics'])} topics" + (
            f"; not recorded: {', '.join(sorted(missing))}" if missing else '')
        status = DiagnosticStatus(
            name=f"{self.get_fully_qualified_name().lstrip('/')}: bag",
            hardware_id=str(self.path), level=level, message=message)
        status.values = [KeyValue(key=k, value=str(s[k]))
                         for k in ('received', 'written', 'lost')]
        status.values.append(KeyValue(key='unrecordable', value=str(len(missing))))
        status.values += [KeyValue(key=f'{n} written/received',
                                   value=f"{t['written']}/{t['received']}")
                          for n, t in s['topics'].items()]
        return status

    def close(self) -> dict:
        """Stop recording, close the bag (metadata record, summary) and return `summary()`."""
        for sub in self._recorded.values():
            self.destroy_subscription(sub)
        self._recorded.clear()
        if self.writer.closed:
            result = self.summary()
            if not self._closed_logged:
                self._closed_logged = True
                self._log_closed(result)
            return result
        self._closed_logged = True
        received = {n: self.received.get(n, 0) for n in self.writer.topics}
        error = None
        try:
            # waits for the writer thread (at most CLOSE_TIMEOUT s)
            self.writer.close(custom_data={'orthowrist.received': json.dumps(received)})
        except BagWriteError as exc:
            self.failed = self.failed or exc
            error = exc
        result = self.summary()
        if error is not None:
            result['error'] = str(error)
            self.get_logger().error(f'closing {self.path} failed: {error}')
            self.publish_diagnostics()
        self._log_closed(result)
        return result

    def _log_closed(self, result: dict) -> None:
        log = self.get_logger().error if result['error'] or result['lost'] else \
            self.get_logger().info
        log(f"closed {self.path}: {result['written']} of {result['received']} received "
            f"messages written, {result['lost']} lost")


def main(args: Optional[List[str]] = None) -> int:
    """Run until SIGINT / SIGTERM / SIGHUP or a write error; close the bag; the exit status.

    0, or 1 when the bag holds less than was received (a write error, messages lost).
    """
    def finish(node: RecorderNode) -> int:
        result = node.close()
        print(json.dumps(result), flush=True)
        return 1 if result['error'] or result['lost'] else 0
    return run_until_done('recorder_node', RecorderNode, [NODE_SPECS],
                          __doc__.split('\n\n')[0], args, lambda node: node.failed is not None,
                          finish, fatal=(BagWriteError, OSError), poll=0.05)


if __name__ == '__main__':
    sys.exit(main())
