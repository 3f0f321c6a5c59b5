"""Report figures (the paper's Fig. 6-8 and errors against time): functions that draw into
given matplotlib axes and return them, for notebooks and scripts, and the PNG writers of the
report pages built on them.

Nothing here selects a matplotlib backend or touches pyplot: the writers draw on a bare
:class:`matplotlib.figure.Figure` (rendered by Agg when saved), so importing this module keeps
a notebook's inline plotting.

    fig, ax = plt.subplots()
    plot_height({"statetime": st, "scipy": ref}, ax=ax)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from statetime.reports.compare.metrics import HEADLINE_QUANTITIES, QUANTITIES, error_series
from statetime.solvers import comparison_pairs, solver_class

DPI = 110  # PNG resolution of every report figure


def style(name: str) -> dict:
    """Line keywords of a solver's curves, from its registered class."""
    return dict(solver_class(name).style)


def label(name: str) -> str:
    return solver_class(name).label


FIGURES = {
    "height": "Height x1 against time (paper Fig. 6)",
    "velocity_drag": "Vertical velocity and drag against time (paper Fig. 7)",
    "rates": "Despun angular rates against time (paper Fig. 8)",
    "errors": "Errors between solvers against time (log scale)",
}


def _runs(trajectories) -> dict:
    """{solver name: Trajectory} from a dict, a list of trajectories or one trajectory."""
    if isinstance(trajectories, dict):
        return trajectories
    if hasattr(trajectories, "solver"):
        trajectories = [trajectories]
    return {tr.solver: tr for tr in trajectories}


def _axes(axes, rows: int, figsize):
    """The given axes (one, or a sequence of ``rows``), or new ones on a bare Figure."""
    if axes is None:
        return Figure(figsize=figsize).subplots(rows, 1, sharex=True)
    if rows > 1 and len(axes) != rows:
        raise ValueError(f"needs {rows} axes, got {len(axes)}")
    return axes


def plot_height(trajectories, ax=None):
    """Height x1 (m) against time for each trajectory, into ``ax`` (new when None); returns it."""
    ax = _axes(ax, 1, (7, 3.6))
    for name, tr in _runs(trajectories).items():
        ax.plot(tr.t, tr.x[:, 0], label=f"{label(name)}: x1(T) = {tr.x[-1, 0]:.6f} m", **style(name))
    ax.set(xlabel="t [s]", ylabel="height x1 [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_velocity_drag(trajectories, axes=None):
    """Vertical velocity (m/s) and drag (N) against time, into two axes; returns them."""
    ax1, ax2 = _axes(axes, 2, (7, 5))
    for name, tr in _runs(trajectories).items():
        ax1.plot(tr.t, tr.v[:, 0], label=label(name), **style(name))
        ax2.plot(tr.t, tr.drag, label=label(name), **style(name))
    ax1.set(ylabel="vertical velocity v1 [m/s]")
    ax2.set(xlabel="t [s]", ylabel="drag D [N]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return ax1, ax2


def plot_rates(trajectories, axes=None):
    """The despun angular rates omega1..3 (rad/s) against time, into three axes; returns them."""
    axes = _axes(axes, 3, (7, 6))
    for name, tr in _runs(trajectories).items():
        for i, ax in enumerate(axes):
            ax.plot(tr.t, tr.omega[:, i], label=label(name), **style(name))
    for i, ax in enumerate(axes):
        ax.set(ylabel=f"omega{i + 1} [rad/s]")
        ax.grid(alpha=0.3)
        low, high = ax.get_ylim()
        if high - low < 1e-9:  # a rate that stays zero: show it as zero, not as round-off
            ax.set_ylim(-1.0, 1.0)
    axes[0].legend(fontsize=8)
    axes[-1].set(xlabel="t [s]")
    return axes


ERROR_PANELS = tuple((q, QUANTITIES[q].axis_label()) for q in HEADLINE_QUANTITIES)


def plot_errors(trajectories, axes=None):
    """Errors between the compared pairs (statetime.solvers.comparison_pairs) against time, log
    scale, one axis per quantity of ERROR_PANELS; returns the axes."""
    runs = _runs(trajectories)
    axes = _axes(axes, len(ERROR_PANELS), (7, 6.5))
    for a, b in comparison_pairs():
        if a not in runs or b not in runs:
            continue
        series = error_series(runs[a], runs[b], tuple(q for q, _ in ERROR_PANELS))
        for ax, (q, _) in zip(axes, ERROR_PANELS, strict=True):
            ax.semilogy(runs[a].t, np.maximum(np.abs(series[q][0]), 1e-17), lw=0.9, label=f"{label(a)} vs {label(b)}")
    for ax, (_, ylabel) in zip(axes, ERROR_PANELS, strict=True):
        ax.set(ylabel=ylabel)
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    axes[-1].set(xlabel="t [s]")
    return axes


def save_figure(fig, path: Path) -> Path:
    """Lay out and write ``fig`` at DPI (and close it, if pyplot manages it); returns ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    if fig.canvas.manager is not None:  # made by pyplot, which is then already imported
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path


def _figure_of(axes):
    return np.ravel(axes)[0].figure


def height_figure(trajectories, path: Path) -> Path:
    return save_figure(_figure_of(plot_height(trajectories)), path)


def velocity_drag_figure(trajectories, path: Path) -> Path:
    return save_figure(_figure_of(plot_velocity_drag(trajectories)), path)


def rates_figure(trajectories, path: Path) -> Path:
    return save_figure(_figure_of(plot_rates(trajectories)), path)


def errors_figure(trajectories, path: Path) -> Path:
    return save_figure(_figure_of(plot_errors(trajectories)), path)


def scenario_figures(trajectories: dict, directory: Path) -> dict[str, Path]:
    """Write every figure of a scenario page; only converged runs are drawn."""
    runs = {name: tr for name, tr in trajectories.items() if tr.ok}
    if not runs:
        return {}
    directory.mkdir(parents=True, exist_ok=True)
    makers = {"height": height_figure, "velocity_drag": velocity_drag_figure, "rates": rates_figure}
    out = {key: make(runs, directory / f"{key}.png") for key, make in makers.items()}
    if len(runs) > 1:
        out["errors"] = errors_figure(runs, directory / "errors.png")
    return out
