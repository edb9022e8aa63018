"""`orthowrist urdf` and `orthowrist animate`: the URDF of a parameter file, a bag as a movie.

Thin glue: argument parsing and output; the URDF comes from orthowrist_ros.model.urdf, the
frames from orthowrist_ros.analysis.animate.
"""

import argparse
import sys
from pathlib import Path

from . import config_parameters, DEFAULT_CONFIG, writing


def cmd_urdf(args: argparse.Namespace) -> int:
    """Print the URDF of the wrist described by --config (or the built-in defaults)."""
    from ..model.urdf import urdf_text

    params = config_parameters(args.config)
    source = args.config or 'the built-in defaults (= config/wrist.yaml)'
    sys.stdout.write(urdf_text(params, source=source))
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """Render the mechanism from a bag's joint_states into a GIF or an mp4; 1 if damaged."""
    from ..analysis import animate
    from .analysis_cmds import damage_status

    params = config_parameters(args.config or None, DEFAULT_CONFIG)
    out = Path(args.out) if args.out else Path(args.bag).with_suffix('.gif')
    with writing(out):
        result = animate.animate_bag(
            args.bag, out, params, start=args.start, end=args.end, fps=args.fps,
            width=args.width, dpi=args.dpi, title=args.title, torque=args.torque,
            progress=None if args.quiet else animate.stderr_progress)
    print(f'{result.path}: {result.frames} frames, {result.seconds:.2f} s of the bag '
          f'at {result.fps:g} fps, {result.path.stat().st_size / 1e6:.2f} MB')
    for line in result.damage:
        print(f'DAMAGED: {line}')
    return damage_status('animate', result.damage, args.accept_damaged)


def register(sub: argparse._SubParsersAction) -> None:
    """Add `urdf` and `animate` to the `orthowrist` parser."""
    from .analysis_cmds import add_accept_damaged

    p = sub.add_parser('urdf', help='print the URDF of the wrist (from a parameter file)')
    p.add_argument('--config', help='ROS 2 parameter file (default: built-in = '
                   'config/wrist.yaml)')
    p.set_defaults(func=cmd_urdf)

    p = sub.add_parser('animate', help="render a bag's joint_states as a GIF (or mp4)")
    p.add_argument('bag', help='rosbag2 MCAP file with joint_states')
    p.add_argument('--out', help='output .gif (Pillow) or .mp4 (needs ffmpeg); default: '
                   'BAG with .gif')
    p.add_argument('--start', type=float, default=0.0,
                   help='start [s] from the first joint state (default 0)')
    p.add_argument('--end', type=float, default=None,
                   help='end [s] from the first joint state (default: the last one)')
    p.add_argument('--fps', type=float, default=15.0,
                   help='frames per second of bag time (real-time playback; default 15)')
    p.add_argument('--width', type=float, default=8.0, help='figure width [in] (default 8)')
    p.add_argument('--dpi', type=float, default=100.0, help='dots per inch (default 100)')
    p.add_argument('--torque', choices=('joint_states', 'torque_commands'),
                   default='joint_states', help='torques drawn: delivered (joint_states '
                   'effort, default) or feed-forward (torque_commands, with a tool_wrench load)')
    p.add_argument('--title', default=None, help='title line (default: the bag name)')
    p.add_argument('--config', help=f'wrist parameters for the limits and the tool (default: '
                   f'{DEFAULT_CONFIG} when present)')
    p.add_argument('--quiet', action='store_true', help='no progress bar on stderr')
    add_accept_damaged(p)
    p.set_defaults(func=cmd_animate)
