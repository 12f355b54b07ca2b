"""
Draw the planner figures on :class:`matplotlib.figure.Figure` objects.

Every figure is a ``Figure`` saved with ``fig.savefig``; pyplot is never imported, so importing
this module (or any :mod:`ripf_nav.report` module) leaves the user's matplotlib backend alone.
With the other :mod:`ripf_nav.report` modules, the only code that imports matplotlib.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
import numpy as np

#: Each method's colour in every figure (a run's world figure: :mod:`ripf_nav.report.run_plot`).
METHOD_COLOURS = {'tapf': 'tab:red', 'rt-apf': 'tab:orange', 'i-apf': 'tab:purple',
                  'ri-apf': 'tab:blue', 'ri-apf-plus': 'tab:green'}


def save_figure(fig: Figure, path, dpi: int = 120, bbox_inches='tight') -> Path:
    """
    Write ``fig`` to ``path`` (its folder created); the format follows the suffix.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to write.
    path : str or pathlib.Path
        Output file, e.g. ``out/fig9.png``.
    dpi : int
        Resolution [dots per inch].
    bbox_inches : str or None
        ``'tight'`` crops the margins; ``None`` keeps the figure size.

    Returns
    -------
    pathlib.Path
        ``path``.

    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches=bbox_inches)
    return out


def plot_tracking_signals(path, signals, dt: float) -> Path:
    """
    Plot each method's tracking signals and force magnitudes over time (Fig. 10).

    Per method e(t), g_hat(t), b_hat(t), tau(t), V(t) with its bound (28), and the attractive
    and repulsive force magnitudes.  ``signals`` maps method -> (records of
    ``DynamicsMotion.arrays()``, simulate trace); ``dt`` is the control period [s].
    """
    fig = Figure(figsize=(11, 9))
    axes = fig.subplots(3, 2, sharex=True)
    for method, (rec, trace) in signals.items():
        colour = METHOD_COLOURS.get(method)
        t = rec['t']
        label = method.upper()
        axes[0, 0].plot(t, rec['e'][:, 0], color=colour, label=f'{label} e1 [m/s]')
        axes[0, 0].plot(t, rec['e'][:, 1], color=colour, ls='--', label=f'{label} e2 [rad/s]')
        for i, style in enumerate(('-', '--', ':')):
            axes[0, 1].plot(t, rec['g_hat'][:, i], color=colour, ls=style,
                            label=f'{label} g_hat{i + 1}')
        axes[1, 0].plot(t, rec['b_hat'][:, 0], color=colour, label=f'{label} b_hat1')
        axes[1, 0].plot(t, rec['b_hat'][:, 1], color=colour, ls='--', label=f'{label} b_hat2')
        axes[1, 1].plot(t, rec['tau'][:, 0], color=colour, label=f'{label} tau_R')
        axes[1, 1].plot(t, rec['tau'][:, 1], color=colour, ls='--', label=f'{label} tau_L')
        axes[2, 0].plot(t, rec['V'], color=colour, label=f'{label} V')
        axes[2, 0].plot(t, rec['V_bound'], color=colour, ls=':', label=f'{label} bound')
        cycles = np.arange(1, len(trace['attractive']) + 1) * dt
        axes[2, 1].plot(cycles, trace['attractive'][:, 0], color=colour,
                        label=f'{label} |F_att|')
        axes[2, 1].fill_between(cycles, trace['repulsive'][:, 0], color=colour, alpha=0.25,
                                label=f'{label} |sum F_rep|')
    titles = ('tracking error e = u - u_d', 'parameter estimates g_hat',
              'disturbance-bound estimates b_hat', 'wheel torques [N m]',
              'Lyapunov function (28) and V(0) + (b1 + b2) int rho', 'force magnitudes')
    for ax, title in zip(axes.flat, titles):
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc='best')
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')
    fig.tight_layout()
    return save_figure(fig, path, dpi=110, bbox_inches=None)
