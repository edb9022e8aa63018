"""`orthowrist bag info|play|recover`: inspect, replay and repair rosbag2 MCAP bags."""

import argparse
import datetime
import json
import sys
import time
from typing import Any, List

from ..errors import InputError


def register(subparsers: Any) -> None:
    """Add the `bag` subcommand and its `info`, `play` and `recover` subcommands."""
    bag = subparsers.add_parser('bag', help='inspect, replay and repair bags (.mcap)')
    sub = bag.add_subparsers(dest='bag_command', metavar='BAG_COMMAND')
    sub.required = True

    info = sub.add_parser('info', help='topics, types, counts and duration of a bag')
    info.add_argument('bag', help='the .mcap file')
    info.add_argument('--json', action='store_true', help='print the report as JSON')
    info.set_defaults(func=cmd_info)

    play = sub.add_parser('play', help='replay a bag with its timing and QoS')
    play.add_argument('bag', help='the .mcap file')
    play.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    play.add_argument('--loop', action='store_true', help='start again at the end')
    play.add_argument('--topics', nargs='+', default=[], metavar='TOPIC',
                      help='bag topics to play (default all but /parameter_events and '
                      'model_parameters, played only when named)')
    play.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                      help='publish bag topic FROM as TO')
    play.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                      help='skip S seconds of bag time')
    play.add_argument('--clock', type=float, nargs='?', const=100.0, default=0.0, metavar='HZ',
                      help='publish /clock with the bag time at HZ (default 100 Hz)')
    play.add_argument('--delay', type=float, default=0.5, metavar='S',
                      help='wait S seconds for subscribers before playing (default 0.5)')
    play.add_argument('--json', action='store_true', help='print the report as JSON')
    play.set_defaults(func=cmd_play)

    recover = sub.add_parser('recover', help='rewrite a damaged/unclosed bag into a valid one')
    recover.add_argument('bag', help='the .mcap file')
    recover.add_argument('-o', '--output', default=None,
                         help='output file (default: rewrite in place, keep BAG.damaged)')
    recover.add_argument('--json', action='store_true', help='print the report as JSON')
    recover.set_defaults(func=cmd_recover)


def _stamp(ns: Any) -> str:
    if ns is None:
        return '-'
    when = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
    return f'{when.isoformat(timespec="milliseconds")} ({ns} ns)'


def format_info(report: dict) -> str:
    """Human-readable form of `bag_info()`."""
    lines = [
        f"File:        {report['path']} ({report['size_bytes']} bytes)",
        f"Closed:      {'yes' if report['complete'] else 'no (not closed properly)'}",
        f"Duration:    {report['duration_s']:.6f} s",
        f"Start:       {_stamp(report['start_ns'])}",
        f"End:         {_stamp(report['end_ns'])}",
        f"Messages:    {report['message_count']}",
        'Topics:',
    ]
    width = max([len(t['name']) for t in report['topics']] + [5])
    twidth = max([len(t['type']) for t in report['topics']] + [4])
    for topic in report['topics']:
        received = topic['received']
        extra = '' if received is None else (
            f"  received {received}, lost {received - topic['count']}")
        lines.append(f"  {topic['name']:<{width}}  {topic['type']:<{twidth}}  "
                     f"{topic['count']:>9} msgs{extra}")
    for damage in report['damage']:
        lines.append(f"DAMAGED: {damage['message']}")
    return '\n'.join(lines)


def cmd_info(args: argparse.Namespace) -> int:
    """Print a bag's topics, types, counts and duration; exit 1 if it is damaged."""
    from orthowrist_ros.bag.reader import bag_info

    report = bag_info(args.bag)
    print(json.dumps(report, indent=2) if args.json else format_info(report))
    for damage in report['damage']:
        print(f"orthowrist bag info: {damage['message']}", file=sys.stderr)
    return 1 if report['damage'] else 0


def cmd_recover(args: argparse.Namespace) -> int:
    """Rewrite the readable part of a bag into a properly closed bag."""
    from orthowrist_ros.bag.recover import recover

    report = recover(args.bag, args.output)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"recovered {report['messages']} messages into {report['output']}")
        for name, count in report['topics'].items():
            print(f'  {name}: {count}')
        for damage in report['damage']:
            print(f'  damage skipped: {damage}')
        if report['kept_original']:
            print(f"  original kept as {report['kept_original']}")
    return 0


def _play_parameters(args: argparse.Namespace) -> List[Any]:
    from rclpy.parameter import Parameter

    return [
        Parameter('bag', value=str(args.bag)), Parameter('rate', value=float(args.rate)),
        Parameter('loop', value=bool(args.loop)),
        Parameter('topics', value=list(args.topics) or ['']),
        Parameter('remap', value=list(args.remap) or ['']),
        Parameter('start_offset', value=float(args.start_offset)),
        Parameter('clock_frequency', value=float(args.clock)),
        Parameter('start_delay', value=float(args.delay)),
    ]


def _print_play(args: argparse.Namespace, report: dict) -> None:
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        total = sum(report['published'].values())
        print(f"played {total} messages of {args.bag} in {report['wall_time_s']:.3f} s"
              f" ({report['loops']} loops)")
        for name, count in report['published'].items():
            print(f'  {name}: {count}')
    for damage in report['damage']:
        print(f'orthowrist bag play: {damage}; the readable part was played', file=sys.stderr)
    sys.stdout.flush()


def cmd_play(args: argparse.Namespace) -> int:
    """Replay a bag until it ends (or SIGINT / SIGTERM / SIGHUP); exit 1 if it is damaged."""
    import rclpy
    from rclpy.context import Context
    from rclpy.exceptions import ParameterException
    from rclpy.signals import SignalHandlerOptions

    from orthowrist_ros.bag.playback import parse_remaps
    from orthowrist_ros.nodes.player_node import PlayerNode
    from orthowrist_ros.runtime.process_exit import bounded_teardown
    from orthowrist_ros.runtime.spin import make_executor, spin_nodes

    parse_remaps(args.remap)
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        try:
            node = PlayerNode(context=context, parameter_overrides=_play_parameters(args))
        except ParameterException as exc:
            raise InputError(f'bag play: {exc}') from None
        started = time.monotonic()
        interrupted = spin_nodes([node], context, make_executor(context, 'single'),
                                 until=lambda: node.finished, timeout=0.01)
        report = node.report()
        report['wall_time_s'] = time.monotonic() - started
        report['interrupted'] = interrupted
        # said before the teardown, which is bounded: a hung one loses nothing the run owes
        _print_play(args, report)
    finally:
        with bounded_teardown():
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)
    return 1 if report['damage'] else 0
