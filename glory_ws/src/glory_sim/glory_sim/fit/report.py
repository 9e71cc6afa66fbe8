"""The fit's report figure in the paper's Fig. 6/7 layout (matplotlib, Agg).

Left column: distance of the centre from the start point vs time, speed vs time, and the
drift of each model from the track vs time; right: the path in the xy plane. Each panel
shows the experiment (the track), the nominal model's and the fitted model's open-loop
predictions of the same commands.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .predict import Prediction


def _speed(t: np.ndarray, xy: np.ndarray, window: float = 0.2) -> np.ndarray:
    """Speed (m/s) from positions by a centred difference over `window` s."""
    if len(t) < 3:
        return np.zeros(len(t))
    out = np.zeros(len(t))
    j0 = np.searchsorted(t, t - window / 2)
    j1 = np.minimum(np.searchsorted(t, t + window / 2), len(t) - 1)
    dt = np.maximum(t[j1] - t[j0], 1e-6)
    out = np.hypot(*(xy[j1] - xy[j0]).T) / dt
    return out


def plain_tick_labels(ax) -> None:
    """Tick labels as plain numbers on both axes of `ax` (matplotlib Axes): no offset, no
    scientific notation, and on a log or symlog axis the value itself (`%g`, e.g. 0.184,
    not 1.83999x10^-1), its minor ticks unlabelled."""
    from matplotlib.ticker import FuncFormatter, NullFormatter, ScalarFormatter

    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale in ('log', 'symlog'):
            axis.set_major_formatter(FuncFormatter(lambda v, _pos: f'{v:.3g}'))
            axis.set_minor_formatter(NullFormatter())
        else:
            plain = ScalarFormatter(useOffset=False)
            plain.set_scientific(False)
            axis.set_major_formatter(plain)


def plot_fit(
    out: str | Path,
    track_t: np.ndarray,
    track_xy: np.ndarray,
    nominal: Prediction,
    fitted: Prediction,
    title: str = '',
) -> None:
    """Write the report PNG (experiment vs nominal model vs fitted model)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 7.5))
    a1 = fig.add_subplot(3, 2, 1)
    a2 = fig.add_subplot(3, 2, 3, sharex=a1)
    a3 = fig.add_subplot(3, 2, 5, sharex=a1)
    a4 = fig.add_subplot(1, 2, 2)
    start = track_xy[0]
    series = [
        ('experiment (track)', track_t, track_xy, 'k', '-'),
        ('nominal model', nominal.t, nominal.xy, 'tab:red', '--'),
        ('fitted model', fitted.t, fitted.xy, 'tab:blue', '-'),
    ]
    for label, t, xy, colour, style in series:
        a1.plot(t, np.hypot(*(xy - start).T), style, color=colour, label=label, lw=1.2)
        a2.plot(t, _speed(t, xy), style, color=colour, lw=1.0)
        a4.plot(xy[:, 0], xy[:, 1], style, color=colour, label=label, lw=1.2)
    a3.plot(nominal.t, nominal.drift * 100, '--', color='tab:red', label='nominal')
    a3.plot(fitted.t, fitted.drift * 100, '-', color='tab:blue', label='fitted')
    a3.set_yscale('symlog', linthresh=1.0)
    a1.set_ylabel('distance from start (m)')
    a2.set_ylabel('speed (m/s)')
    a3.set_ylabel('model - track (cm)')
    a3.set_xlabel('t (s)')
    a1.legend(loc='best', fontsize=8)
    a3.legend(loc='best', fontsize=8)
    a4.plot(*start, 'go')
    a4.set_aspect('equal', adjustable='datalim')
    a4.set_xlabel('x (m)')
    a4.set_ylabel('y (m)')
    a4.set_title('path (open loop: the recorded commands through the model)', fontsize=9)
    for a in (a1, a2, a3, a4):
        a.grid(True, alpha=0.3)
        plain_tick_labels(a)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
