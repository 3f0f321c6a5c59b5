"""Report figures (matplotlib, PNG): the paper's Fig. 6-8 and errors against time."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from statetime.reports.compare.metrics import error_series  # noqa: E402

from statetime.solvers import comparison_pairs, solver_class  # noqa: E402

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


def save_figure(fig, path: Path) -> Path:
    """Lay out, write at DPI and close ``fig``; returns ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def height_figure(trajectories: dict, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for name, tr in trajectories.items():
        ax.plot(tr.t, tr.x[:, 0], label=f"{label(name)}: x1(T) = {tr.x[-1, 0]:.6f} m", **style(name))
    ax.set(xlabel="t [s]", ylabel="height x1 [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def velocity_drag_figure(trajectories: dict, path: Path) -> Path:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, tr in trajectories.items():
        ax1.plot(tr.t, tr.v[:, 0], label=label(name), **style(name))
        ax2.plot(tr.t, tr.drag, label=label(name), **style(name))
    ax1.set(ylabel="vertical velocity v1 [m/s]")
    ax2.set(xlabel="t [s]", ylabel="drag D [N]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return save_figure(fig, path)


def rates_figure(trajectories: dict, path: Path) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for name, tr in trajectories.items():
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
    return save_figure(fig, path)


def errors_figure(trajectories: dict, path: Path) -> Path:
    quantities = (("height", "|x1 error| [m]"), ("velocity", "|v error| [m/s]"),
                  ("angular_rate", "|omega error| [rad/s]"))  # fmt: skip
    fig, axes = plt.subplots(len(quantities), 1, figsize=(7, 6.5), sharex=True)
    for a, b in comparison_pairs():
        if a not in trajectories or b not in trajectories:
            continue
        series = error_series(trajectories[a], trajectories[b])
        t = trajectories[a].t
        for ax, (q, _) in zip(axes, quantities, strict=True):
            err = np.abs(series[q][0])
            ax.semilogy(t, np.maximum(err, 1e-17), lw=0.9, label=f"{label(a)} vs {label(b)}")
    for ax, (_, ylabel) in zip(axes, quantities, strict=True):
        ax.set(ylabel=ylabel)
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    axes[-1].set(xlabel="t [s]")
    return save_figure(fig, path)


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
