"""PNG plots of the analyses (matplotlib, Agg backend, no display needed).

Every plot function builds its figure, checks that each axes carries the expected labels (so a
plot never ships without units), saves the PNG and returns a description {path, axes: [{title,
xlabel, ylabel, lines}]} that reports and tests can read.
"""

from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

JOINT_LABELS = ('q1 (actuator_1)', 'q2 (actuator_2)', 'th3 (passive_3)', 'th4 (passive_4)')
PNG_MAGIC = b'\x89PNG\r\n\x1a\n'

PathLike = Union[str, Path]


def _pyplot():
    import matplotlib

    matplotlib.use('Agg', force=True)
    import matplotlib.pyplot as plt

    return plt


def describe_axes(fig) -> List[Dict[str, Any]]:
    """Title, x and y labels and line labels of every axes of a figure."""
    out = []
    for ax in fig.get_axes():
        out.append({'title': ax.get_title(), 'xlabel': ax.get_xlabel(),
                    'ylabel': ax.get_ylabel(),
                    'lines': [line.get_label() for line in ax.get_lines()
                              if not line.get_label().startswith('_')]})
    return out


def save_checked(fig, path: PathLike, expected: Sequence[Dict[str, str]]) -> Dict[str, Any]:
    """Check the axes labels against `expected` (per axes: xlabel, ylabel), then save as PNG.

    Raises ValueError naming the axes and label when one is missing or differs.
    """
    plt = _pyplot()
    axes = describe_axes(fig)
    if len(axes) != len(expected):
        plt.close(fig)
        raise ValueError(f'{path}: {len(axes)} axes, expected {len(expected)}')
    for i, (got, want) in enumerate(zip(axes, expected)):
        for key, value in want.items():
            if got[key] != value:
                plt.close(fig)
                raise ValueError(f'{path}: axes {i} {key} is {got[key]!r}, expected {value!r}')
        if not got['xlabel'] or not got['ylabel']:
            plt.close(fig)
            raise ValueError(f'{path}: axes {i} has no axis label')
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return {'path': str(path), 'axes': axes}


def _ratings(ax, continuous: Optional[float], peak: Optional[float], top: float) -> None:
    if continuous is not None and continuous <= 1.3 * top:
        ax.axhline(continuous, color='tab:purple', ls='--', lw=1.0,
                   label=f'continuous {continuous:g} N m')
    if peak is not None and peak <= 1.3 * top:
        ax.axhline(peak, color='tab:red', ls='--', lw=1.0, label=f'peak {peak:g} N m')


def plot_joint_motion(path: PathLike, t: np.ndarray, q: np.ndarray, qd: np.ndarray,
                      qdd: np.ndarray, title: str = 'Joint motion') -> Dict[str, Any]:
    """Figure 13: joint positions [rad], rates [rad/s], accelerations [rad/s^2] against t [s].

    q, qd, qdd: (N, 4) in JOINT_LABELS order.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    names = (('position', 'position [rad]', q), ('rate', 'rate [rad/s]', qd),
             ('acceleration', 'acceleration [rad/s^2]', qdd))
    for ax, (name, ylabel, values) in zip(axes, names):
        for j, label in enumerate(JOINT_LABELS):
            ax.plot(t, values[:, j], lw=1.0, label=label)
        ax.set_ylabel(ylabel)
        ax.set_title(f'{title}: joint {name}s')
        ax.set_xlabel('time [s]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize=8, ncol=2)
    fig.tight_layout()
    return save_checked(fig, path, [
        {'xlabel': 'time [s]', 'ylabel': 'position [rad]'},
        {'xlabel': 'time [s]', 'ylabel': 'rate [rad/s]'},
        {'xlabel': 'time [s]', 'ylabel': 'acceleration [rad/s^2]'}])


def plot_actuator_torques(path: PathLike, t: np.ndarray, delivered: np.ndarray,
                          commanded: Optional[np.ndarray] = None,
                          t_commanded: Optional[np.ndarray] = None,
                          continuous: Optional[float] = None, peak: Optional[float] = None,
                          title: str = 'Actuator torques') -> Dict[str, Any]:
    """Figure 14: actuator torques [N m] against time [s], one axes per actuator.

    delivered (N, 2): joint_states effort; commanded (M, 2) at t_commanded: feed-forward.
    """
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(t, delivered[:, i], lw=1.2, label=f'T{i + 1} delivered (joint_states)')
        if commanded is not None:
            ax.plot(t_commanded, commanded[:, i], lw=0.9, ls=':',
                    label=f'T{i + 1} feed-forward (torque_commands)')
        top = float(np.max(np.abs(delivered[:, i]))) if delivered.size else 0.0
        _ratings(ax, continuous, peak, top)
        ax.set_title(f'{title}: actuator_{i + 1}')
        ax.set_xlabel('time [s]')
        ax.set_ylabel(f'T{i + 1} [N m]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize=8)
    fig.tight_layout()
    return save_checked(fig, path, [{'xlabel': 'time [s]', 'ylabel': 'T1 [N m]'},
                                    {'xlabel': 'time [s]', 'ylabel': 'T2 [N m]'}])


def plot_torque_vs_radius(path: PathLike, radii: np.ndarray, gammas_deg: Sequence[float],
                          max_torque: np.ndarray) -> Dict[str, Any]:
    """Figure 15: max |T1|, |T2| [N m] against the Traj II radius R [m], a line per gamma.

    max_torque: (len(gammas), len(radii), 2).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for i, ax in enumerate(axes):
        for g, gamma in enumerate(gammas_deg):
            ax.plot(radii, max_torque[g, :, i], marker='o', ms=3,
                    label=f'gamma = {gamma:g} deg')
        ax.set_title(f'Traj II, V = 1 m/s: max |T{i + 1}|')
        ax.set_xlabel('radius R [m]')
        ax.set_ylabel(f'max |T{i + 1}| [N m]')
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return save_checked(fig, path, [{'xlabel': 'radius R [m]', 'ylabel': 'max |T1| [N m]'},
                                    {'xlabel': 'radius R [m]', 'ylabel': 'max |T2| [N m]'}])


def plot_torque_vs_force(path: PathLike, forces: np.ndarray, max_torque: np.ndarray,
                         tool_length: float, continuous: Optional[float] = None,
                         peak: Optional[float] = None, figure: str = '') -> Dict[str, Any]:
    """Figures 16-18: max |T1|, |T2| [N m] against the machining force F_c [N], one L_c [m].

    max_torque: (len(forces), 2).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(1, 1, figsize=(7.5, 4.8))
    ax.plot(forces, max_torque[:, 0], marker='o', ms=3, label='max |T1|')
    ax.plot(forces, max_torque[:, 1], marker='s', ms=3, label='max |T2|')
    _ratings(ax, continuous, peak, float(np.max(max_torque)))
    prefix = f'{figure}: ' if figure else ''
    ax.set_title(f'{prefix}Traj II R = 0.15 m, gamma = 45 deg, L_c = {tool_length:g} m')
    ax.set_xlabel('machining force F_c [N]')
    ax.set_ylabel('max actuator torque [N m]')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_checked(fig, path, [{'xlabel': 'machining force F_c [N]',
                                     'ylabel': 'max actuator torque [N m]'}])


def is_png(path: PathLike) -> bool:
    """Whether `path` is a non-empty PNG file (magic bytes and an IHDR with a size)."""
    data = Path(path).read_bytes()[:24]
    if len(data) < 24 or not data.startswith(PNG_MAGIC) or data[12:16] != b'IHDR':
        return False
    width = int.from_bytes(data[16:20], 'big')
    height = int.from_bytes(data[20:24], 'big')
    return width > 0 and height > 0


def png_size(path: PathLike) -> Sequence[int]:
    """(width, height) in pixels from a PNG's IHDR chunk."""
    data = Path(path).read_bytes()[:24]
    return int.from_bytes(data[16:20], 'big'), int.from_bytes(data[20:24], 'big')
