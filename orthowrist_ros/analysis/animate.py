"""Render the mechanism from a bag's joint_states: a GIF (Pillow) or an mp4 (ffmpeg).

    orthowrist animate BAG [--out FILE.gif|.mp4] [--start S --end S --fps F]

Each frame draws the wrist at the joint state nearest before the frame's time (the shapes of
model.geometry, as the URDF and the markers): the links, the tool and its axis, a fading trail
of the tool tip, the workspace cone, and the actuator housings coloured by their torque margin
as the diagnostics levels (green; amber when the RMS torque over `rms_window` s exceeds the
continuous rating; red when |torque| exceeds the peak rating). Beside it, each actuator's
delivered torque (joint_states effort) against the two ratings, on a log scale, with the
frame's time marked. Times are seconds from the first joint state stamp; playback is real
time (one frame every 1 / fps s of bag time). Headless: matplotlib's Agg backend.
"""

import math
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional, Tuple, Union

import numpy as np

from ..model import geometry as geo
from ..model.rms_window import RmsWindow
from ..model.parameters import WristParameters
from ..model.urdf import LINK_COLOURS
from .bagdata import BagDataError, load_bag
from ..errors import InputError

TRAIL_SECONDS = 0.6  # tool-tip history drawn behind the tool [s of bag time]
RMS_WINDOW = 1.0  # as dynamics_node's rms_window default [s]
TORQUE_FLOOR = 0.01  # bottom of the log torque axis [N m]

Progress = Callable[[int, int], None]


@dataclass
class AnimationResult:
    """What animate_bag wrote: the file, frames, the span of bag time and the frame rate."""

    path: Path
    frames: int
    seconds: float
    fps: float
    damage: Tuple[str, ...] = ()  # the bag's damage (bagdata.BagData.damage): drawn as read


def stderr_progress(done: int, total: int) -> None:
    """Draw a progress bar of `done` of `total` frames on stderr (a newline at the end)."""
    width = 30
    filled = int(round(width * done / max(total, 1)))
    sys.stderr.write(f'\rrendering [{"#" * filled}{"." * (width - filled)}] '
                     f'{done}/{total} frames')
    if done >= total:
        sys.stderr.write('\n')
    sys.stderr.flush()


def frame_times(t: np.ndarray, start: float, end: Optional[float], fps: float) -> np.ndarray:
    """Frame times [s] from start to end (default: the last sample) every 1 / fps.

    Raises InputError naming the bad argument when the span is empty or outside the data.
    """
    if not (math.isfinite(fps) and fps > 0.0):
        raise InputError(f'--fps must be positive, got {fps}')
    first, last = float(t[0]), float(t[-1])
    end = last if end is None else float(end)
    if not math.isfinite(start) or not math.isfinite(end) or end <= start:
        raise InputError(f'--start {start} must be before --end {end}')
    if start > last or end < first:
        raise InputError(f'--start {start} .. --end {end} s is outside the joint states, '
                         f'{first:.3f} .. {last:.3f} s from the first stamp')
    start, end = max(start, first), min(end, last)
    return start + np.arange(int(math.floor((end - start) * fps + 1e-9)) + 1) / fps


def _writer(out: Path, fps: float):
    from matplotlib import animation

    suffix = out.suffix.lower()
    if suffix == '.gif':
        return animation.PillowWriter(fps=fps)
    if suffix == '.mp4':
        if shutil.which('ffmpeg') is None:
            raise InputError(f'{out}: an mp4 needs ffmpeg, which is not on PATH here; '
                             'write a GIF instead (--out FILE.gif)')
        return animation.FFMpegWriter(fps=fps, codec='libx264',
                                      extra_args=['-pix_fmt', 'yuv420p'])
    raise InputError(f'{out}: the output must end in .gif or .mp4')


def _torque_levels(t: np.ndarray, tau: np.ndarray, cont: float, peak: float) -> np.ndarray:
    """Level (N, 2) of each sample as the diagnostics would have it (RMS over RMS_WINDOW)."""
    levels = np.zeros(tau.shape, dtype=int)
    for j in range(tau.shape[1]):
        window = RmsWindow(RMS_WINDOW)
        for i in range(tau.shape[0]):
            x = float(tau[i, j])
            rms = window.add(float(t[i]), x) if math.isfinite(x) else math.nan
            levels[i, j] = geo.torque_level(x, rms, cont, peak)
    return levels


class _Scene:
    """The figure's artists, made once and moved per frame."""

    def __init__(self, params: WristParameters, t: np.ndarray, tau: np.ndarray,
                 width: float, title: str, span=None, torque_label: str = 'delivered') -> None:
        import matplotlib
        import matplotlib.ticker

        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        self.params = params
        self.torque_label = torque_label
        act = params.actuators
        self.fig = plt.figure(figsize=(width, width * 0.5), layout='constrained')
        self.fig.get_layout_engine().set(wspace=0.06)
        grid = self.fig.add_gridspec(2, 2, width_ratios=(1.0, 1.0))
        ax = self.fig.add_subplot(grid[:, 0], projection='3d')
        self.ax3d = ax
        reach = 0.15
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_zlim(-reach * 1.2, reach * 0.8)
        ax.set_box_aspect((1.0, 1.0, 1.0), zoom=1.35)
        ax.view_init(elev=12.0, azim=-60.0)
        for axis, name in ((ax.xaxis, 'x'), (ax.yaxis, 'y'), (ax.zaxis, 'z')):
            axis.set_major_locator(matplotlib.ticker.MultipleLocator(0.1))
            axis.set_pane_color((0.96, 0.96, 0.97, 1.0))
            axis.set_label_text(f'{name} [m]', fontsize=6)
            axis.labelpad = -10
        ax.tick_params(labelsize=5, pad=-3)
        self.fig.suptitle(title, fontsize=9)
        self.clock = ax.text2D(0.02, 0.95, '', transform=ax.transAxes, fontsize=7)
        rim = geo.workspace_rim(params.max_tilt, params.tool_length)
        ax.plot(*rim.T, color='0.6', lw=0.8, ls='--')
        for p in rim[:-1:8]:
            ax.plot([0.0, p[0]], [0.0, p[1]], [0.0, p[2]], color='0.75', lw=0.6)
        ax.scatter([0.0], [0.0], [0.0], color='k', s=8)
        self.arcs = {a.body: ax.plot([], [], [], color=LINK_COLOURS[a.body][:3], lw=4.0,
                                     solid_capstyle='round', label=a.body)[0]
                     for a in geo.ARCS}
        self.pins = {s.name: ax.plot([], [], [], color=LINK_COLOURS['wrist_base'][:3],
                                     lw=3.0)[0] for s in geo.PINS}
        self.housings = {s.name: ax.plot([], [], [], lw=9.0, solid_capstyle='butt')[0]
                         for s in geo.HOUSINGS}
        self.tool = ax.plot([], [], [], color='0.3', lw=4.0, solid_capstyle='round')[0]
        self.axis = ax.plot([], [], [], color=(0.9, 0.7, 0.0), lw=1.0, ls=':')[0]
        self.trail = Line3DCollection([np.zeros((2, 3))], linewidths=1.6)
        ax.add_collection3d(self.trail, autolim=False)
        self.tip = ax.plot([], [], [], 'o', color=(0.85, 0.15, 0.45), ms=4.5)[0]
        ax.legend(loc='upper right', fontsize=5.5, frameon=False, handlelength=1.0)

        self.cursor, self.dots, self.panels = [], [], []
        span = (float(t[0]), float(t[-1])) if span is None else span
        top = max(act.max_torque * 2.0, float(np.nanmax(np.abs(tau))) * 1.5)
        for j in range(2):
            pax = self.fig.add_subplot(grid[j, 1])
            pax.set_yscale('log')
            pax.set_ylim(TORQUE_FLOOR, top)
            pax.axhspan(TORQUE_FLOOR, act.continuous_torque, color=geo.LEVEL_COLOURS[0][:3],
                        alpha=0.10)
            pax.axhspan(act.continuous_torque, act.max_torque, color=geo.LEVEL_COLOURS[1][:3],
                        alpha=0.15)
            pax.axhspan(act.max_torque, top, color=geo.LEVEL_COLOURS[2][:3], alpha=0.15)
            pax.axhline(act.continuous_torque, color=geo.LEVEL_COLOURS[1][:3], lw=1.0)
            pax.axhline(act.max_torque, color=geo.LEVEL_COLOURS[2][:3], lw=1.0)
            pax.text(span[0], act.continuous_torque * 1.1,
                     f' continuous {act.continuous_torque:g} N m', fontsize=6, va='bottom')
            pax.text(span[0], act.max_torque * 1.1, f' peak {act.max_torque:g} N m',
                     fontsize=6, va='bottom')
            pax.set_xlim(*span)
            pax.plot(t, np.clip(np.abs(tau[:, j]), TORQUE_FLOOR, None), color='0.25', lw=0.8)
            self.cursor.append(pax.axvline(span[0], color='k', lw=0.8))
            self.dots.append(pax.plot([], [], 'o', ms=5.0)[0])
            pax.set_ylabel(f'|{torque_label} torque| [N m]', fontsize=7)
            pax.tick_params(labelsize=6)
            if j == 1:
                pax.set_xlabel('time from the first joint state [s]', fontsize=7)
            self.panels.append(pax)

    def draw(self, pose: geo.MechanismPose, trail: np.ndarray, now: float, tau, levels) -> None:
        """Move every artist to `pose` at time `now` [s] with torques and levels per actuator."""
        for body, line in self.arcs.items():
            line.set_data_3d(*pose.arcs[body].T)
        for name, line in self.pins.items():
            line.set_data_3d(*pose.pins[name].T)
        for i, (name, line) in enumerate(self.housings.items()):
            line.set_data_3d(*pose.housings[name].T)
            line.set_color(geo.LEVEL_COLOURS[int(levels[i])][:3])
        self.tool.set_data_3d(*pose.tool.T)
        self.axis.set_data_3d(*np.array([[0.0, 0.0, 0.0], 1.3 * pose.tool_tip]).T)
        self.tip.set_data_3d(*pose.tool_tip[:, None])
        if len(trail) >= 2:
            segs = np.stack([trail[:-1], trail[1:]], axis=1)
            alpha = np.linspace(0.0, 1.0, len(segs))
            colours = np.zeros((len(segs), 4))
            colours[:, :3] = (0.85, 0.15, 0.45)
            colours[:, 3] = alpha
            self.trail.set_segments(segs)
            self.trail.set_color(colours)
        else:
            self.trail.set_segments([])
        act = self.params.actuators
        self.clock.set_text(f't = {now:.2f} s')
        for j in range(2):
            self.cursor[j].set_xdata([now, now])
            value = float(tau[j])
            self.dots[j].set_data([now], [max(abs(value), TORQUE_FLOOR)])
            colour = geo.LEVEL_COLOURS[int(levels[j])][:3]
            self.dots[j].set_color(colour)
            share = (abs(value) / act.continuous_torque, abs(value) / act.max_torque)
            self.panels[j].set_title(
                f'actuator_{j + 1}: {value:+.2f} N m {self.torque_label}, {share[0]:.0%} of '
                f'continuous, {share[1]:.0%} of peak', fontsize=7,
                color=tuple(0.7 * c for c in colour))


TORQUE_SOURCES = ('joint_states', 'torque_commands')


def animate_bag(bag: Union[str, Path], out: Union[str, Path], params: WristParameters,
                start: float = 0.0, end: Optional[float] = None, fps: float = 15.0,
                width: float = 8.0, dpi: float = 100.0, title: Optional[str] = None,
                torque: str = 'joint_states',
                progress: Optional[Progress] = None) -> AnimationResult:
    """Write the animation of `bag`'s joint_states to `out` (.gif or .mp4).

    params: the wrist (tool length, workspace cone, torque ratings). start, end: seconds
    from the first joint state stamp. torque: the torques drawn and coloured, the delivered
    ones ('joint_states' effort) or the feed-forward commands ('torque_commands' effort,
    which carry a tool_wrench load that the simulated plant does not see). Raises
    BagDataError for a bag without those topics and InputError for a bad span, frame rate,
    torque source or output name.
    """
    out = Path(out)
    if torque not in TORQUE_SOURCES:
        raise InputError(f'torque source must be one of {list(TORQUE_SOURCES)}, got {torque!r}')
    for name, value in (('--width', width), ('--dpi', dpi)):
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f'{name} must be positive and finite, got {value}')
    writer = _writer(out, fps)
    data = load_bag(bag, topics=sorted({'joint_states', torque}))
    data.require('joint_states', torque)
    js = data.joint_states
    keep = np.isfinite(js.position).all(axis=1)
    if not keep.any():
        raise BagDataError(f'{bag}: no joint state carries all four joint positions')
    js = js.select(keep)
    t = data.seconds(js.stamp_ns)
    series = getattr(data, torque)
    t_tau = data.seconds(series.stamp_ns)
    tau = series.third[:, :2]
    times = frame_times(t, start, end, fps)
    act = params.actuators
    levels = _torque_levels(t_tau, tau, act.continuous_torque, act.max_torque)
    coms = {b.name: b.com for b in params.bodies}
    scene = _Scene(params, t_tau, tau, width, title or Path(bag).name,
                   span=(float(times[0]), float(times[-1]) + 0.5 / fps),
                   torque_label='feed-forward' if torque == 'torque_commands' else 'delivered')
    index = np.clip(np.searchsorted(t, times, side='right') - 1, 0, len(t) - 1)
    index_tau = np.clip(np.searchsorted(t_tau, times, side='right') - 1, 0, len(t_tau) - 1)
    out.parent.mkdir(parents=True, exist_ok=True)
    import matplotlib.pyplot as plt
    try:
        with writer.saving(scene.fig, str(out), dpi):
            for k, (now, i, j) in enumerate(zip(times, index, index_tau)):
                pose = geo.mechanism_pose(js.position[i], params.tool_length, coms)
                lo = np.searchsorted(t, now - TRAIL_SECONDS)
                step = max(1, (i + 1 - lo) // 60)  # at most ~60 segments
                hist = js.position[lo:i + 1:step]
                trail = np.array([geo.mechanism_pose(qq, params.tool_length).tool_tip
                                  for qq in hist]) if len(hist) else np.zeros((0, 3))
                scene.draw(pose, trail, float(now), tau[j], levels[j])
                writer.grab_frame()
                if progress is not None:
                    progress(k + 1, len(times))
    finally:
        plt.close(scene.fig)
    return AnimationResult(out, len(times), float(times[-1] - times[0]), fps,
                           tuple(data.damage))
