"""Report figures (height, velocity and drag, rates, errors and the adapted mesh against time):
functions that draw into given matplotlib axes and return them, for notebooks and scripts, and the
PNG and SVG writers of the report pages built on them.

Every helper takes ``ax=``: one Axes, or a sequence of as many as it has panels (``axes=`` is
the same argument under its other name). Without one it makes its figure through pyplot, so
``plt.show()`` shows it; the report writers draw on a bare :class:`matplotlib.figure.Figure`
instead (rendered by Agg when saved), and importing this module selects no backend.

    fig, ax = plt.subplots()
    plot_height({"k = 2": run2, "k = 3": run3, "SciPy": ref}, ax=ax)   # labels of one's own
    plot_rates([run2, run3, ref], ax=ax)                               # labelled from their solvers

Runs are given as one Trajectory, a list (labelled by their solver, and, for several runs of one
solver, by the settings in which they differ) or a dict of label -> Trajectory. Any number of runs
of one solver are drawn, each in its own colour. Where several panels share one Axes, each run
keeps its one colour and the panels' quantities are told apart by line style (the three rates,
the error quantities; drag on a second y axis), all of them in one legend. A series that
oscillates faster than a panel can show (the despun transverse rates over seconds) is drawn as its
envelope: the least and greatest value per bin (at most ENVELOPE_BINS, each spanning two
oscillations or more), instead of a solid block of lines.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from statetime.reports.compare.metrics import error_series, measures, on_common_rows
from statetime.running.outputs import write_atomic
from statetime.solvers import comparison_pairs, gate_pair, solver_class

DPI = 110  # PNG resolution of every report figure
FORMATS = ("png", "svg")  # every report figure is written in each
ENVELOPE_BINS = 400  # bins of an envelope (about a panel's width in pixels)
MAX_WIGGLES = 300  # sign changes about its mean beyond which a series is drawn as its envelope


def style(name: str) -> dict:
    """Line keywords of a solver's curves, from its registered class."""
    return dict(solver_class(name).style)


def label(name: str) -> str:
    return solver_class(name).label


FIGURES = {
    "states": "The state against time, field by field",
    "height": "Height x1 against time",
    "velocity_drag": "Vertical velocity and drag against time",
    "rates": "Despun angular rates against time",
    "errors": "Errors against the reference over time, each solver's own (log scale)",
    "mesh": "Element lengths of the adapted state-time mesh against time, and the pulse train",
}
PAPER_FIGURES = {"height": 6, "velocity_drag": 7, "rates": 8}  # the seed paper's figure of each, for its flights
PAPER_TAG = "paper"  # the tag of the bundled scenarios that are the seed paper's cases


def caption(key: str, scenario) -> str:
    """Figure ``key``'s caption on ``scenario``'s page: about that flight, with the seed paper's figure
    number only where the scenario is one of the paper's cases (tagged PAPER_TAG)."""
    paper = f" (paper Fig. {PAPER_FIGURES[key]})" if PAPER_TAG in scenario.tags and key in PAPER_FIGURES else ""
    return f"{FIGURES[key]}: {scenario.name}{paper}"


@dataclass(frozen=True)
class Curve:
    """One run as the figures draw it: its label, line keywords and trajectory."""

    label: str
    style: dict
    run: object


def curves(trajectories) -> list[Curve]:
    """The runs to draw (see the module docstring), each with its label and style: a solver's
    first run in the solver's style, its further runs in the same line style and the next colours."""
    if isinstance(trajectories, dict):
        items = [(str(key), run) for key, run in trajectories.items()]
        items = [(label(key) if key == run.solver else key, run) for key, run in items]
    else:
        runs = [trajectories] if hasattr(trajectories, "solver") else list(trajectories)
        items = list(zip(_labels(runs), runs, strict=True))
    out, seen = [], {}
    taken = {style(run.solver).get("color") for _, run in items}
    spare = iter([f"C{i}" for i in range(10) if f"C{i}" not in taken] * len(items))
    for text, run in items:
        keywords = style(run.solver)
        count = seen[run.solver] = seen.get(run.solver, 0) + 1
        if count > 1:  # the solver's colour is its first run's; the others take colours no solver has
            keywords["color"] = next(spare)
        out.append(Curve(text, keywords, run))
    return out


def _labels(runs: list) -> list[str]:
    """A label per run: its solver's, and for several runs of one solver the settings in which
    they differ (``state-time order=3``), else their position."""
    labels = []
    for run in runs:
        same = [r for r in runs if r.solver == run.solver]
        text = label(run.solver)
        if len(same) > 1:
            settings = [r.info.get("settings", {}) for r in same]
            keys = sorted({k for st in settings for k in st if any(st.get(k) != o.get(k) for o in settings)})
            mine = run.info.get("settings", {})
            differ = " ".join(f"{k}={mine.get(k)}" for k in keys)
            text += f" {differ}" if differ else f" #{[r is run for r in same].index(True) + 1}"
        labels.append(text)
    return labels


def _axes(ax, axes, rows: int, figsize):
    """The given axes (``ax`` or, its other name, ``axes``: one Axes, or a sequence of ``rows``), or
    new ones on a pyplot figure. One Axes for several panels comes back as that Axes ``rows`` times
    (the panels share it)."""
    if ax is not None and axes is not None:
        raise TypeError("give ax= or axes= (the same argument), not both")
    given = ax if ax is not None else axes
    if given is None:
        import matplotlib.pyplot as plt

        made = plt.subplots(rows, 1, sharex=True, figsize=figsize)[1]
        return [made] if rows == 1 else list(made)
    if hasattr(given, "plot"):
        return [given] * rows
    given = list(np.ravel(given))
    if len(given) != rows:
        raise ValueError(f"needs one Axes or {rows}, got {len(given)}")
    return given


LINE_STYLES = ("-", "--", ":", "-.")  # the quantities of panels that share one Axes, in their order


def _restyled(curve: Curve, index: int) -> Curve:
    """``curve`` in its colour with the line style of the ``index``-th quantity on a shared Axes."""
    style = {k: v for k, v in curve.style.items() if k not in ("ls", "linestyle")}
    return Curve(curve.label, {**style, "ls": LINE_STYLES[index % len(LINE_STYLES)]}, curve.run)


def _legend(ax, *others) -> None:
    """One legend on ``ax`` with the lines of ``others`` too (a second y axis)."""
    handles, labels = ax.get_legend_handles_labels()
    for other in others:
        more = other.get_legend_handles_labels()
        handles, labels = handles + more[0], labels + more[1]
    if handles:
        ax.legend(handles, labels, fontsize=8)


def _draw(ax, t, y, curve: Curve, text: str | None = None):
    """``y`` against ``t``, or its envelope where it oscillates faster than the panel shows."""
    text = curve.label if text is None else text
    wiggles = np.count_nonzero(np.diff(np.sign(y - np.mean(y))))
    if wiggles <= MAX_WIGGLES or len(t) < 4 * ENVELOPE_BINS:
        return ax.plot(t, y, label=text, **curve.style)
    # each bin spans two oscillations or more (two sign changes each), so its extremes are the envelope's
    bins = np.array_split(np.arange(len(t)), min(ENVELOPE_BINS, wiggles // 4))
    tb = np.array([t[b].mean() for b in bins])  # ENVELOPE_BINS means: a loop over bins, not rows
    low, high = np.array([y[b].min() for b in bins]), np.array([y[b].max() for b in bins])
    edges = ax.plot(tb, high, label=f"{text} (envelope)", **{**curve.style, "lw": 0.8})
    edges += ax.plot(tb, low, **{**curve.style, "lw": 0.8})
    ax.fill_between(tb, low, high, color=edges[0].get_color(), alpha=0.15, lw=0)
    return edges


SIZES = {
    "states": (7, 6),
    "height": (7, 3.6),
    "velocity_drag": (7, 5),
    "rates": (7, 6),
    "errors": (7, 6.5),
    "mesh": (7, 3.2),
}


def plot_states(trajectories, ax=None, *, axes=None):
    """Each field of the runs' state against time (a model of one's own draws its state this way), one
    axis per field, its components in LINE_STYLES in their order (one Axes: every component of every
    field, in LINE_STYLES in state order); the legend names the runs, one entry each (a state of many
    components would list them all); returns the axes (or the one Axes). The runs are of one model."""
    drawn = curves(trajectories)
    fields = drawn[0].run.layout.fields if drawn else ()
    axes = _axes(ax, axes, max(len(fields), 1), (7, 1.0 + 2.2 * max(len(fields), 1)))
    shared = len(axes) > 1 and axes[0] is axes[1]
    for c in drawn:
        styled = 0  # the components drawn so far: a shared Axes tells them apart by line style
        for panel, f in zip(axes, fields, strict=False):
            values = c.run.field(f.name)
            several = f.size > 1 or shared
            for j, component in enumerate(f.components):
                curve = _restyled(c, styled if shared else j) if several else c
                _draw(panel, c.run.t, values[:, j], curve, c.label if styled == 0 else f"_{component}")
                styled += 1
    for panel, f in zip(axes[:1] if shared else axes, fields, strict=False):
        panel.set(ylabel="state" if shared else f"{f.name} [{f.unit}]")
        panel.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set(xlabel="t [s]")
    return axes[0] if shared else axes


def plot_height(trajectories, ax=None, *, axes=None):
    """Height x1 (m) against time for each run, into ``ax`` (new when None); returns it."""
    (ax,) = _axes(ax, axes, 1, SIZES["height"])
    for c in curves(trajectories):
        _draw(ax, c.run.t, c.run.x[:, 0], c, f"{c.label}: x1(T) = {c.run.x[-1, 0]:.6f} m")
    ax.set(xlabel="t [s]", ylabel="height x1 [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_velocity_drag(trajectories, ax=None, *, axes=None):
    """Vertical velocity (m/s) and drag (N) against time, into two axes (one Axes: drag on a second
    y axis, dashed, in one legend with the velocities); returns them."""
    ax1, ax2 = _axes(ax, axes, 2, SIZES["velocity_drag"])
    twin = ax2 is ax1
    if twin:
        ax2 = ax1.twinx()
    for c in curves(trajectories):
        _draw(ax1, c.run.t, c.run.v[:, 0], _restyled(c, 0) if twin else c, f"{c.label}: v1" if twin else None)
        _draw(ax2, c.run.t, c.run.drag, _restyled(c, 1) if twin else c, f"{c.label}: drag" if twin else None)
    ax1.set(ylabel="vertical velocity v1 [m/s]")
    ax2.set(xlabel="t [s]", ylabel="drag D [N]")
    ax1.grid(alpha=0.3)
    if twin:
        _legend(ax1, ax2)
    else:
        ax2.grid(alpha=0.3)
        ax1.legend(fontsize=8)
        ax2.legend(fontsize=8)
    return ax1, ax2


def plot_rates(trajectories, ax=None, *, axes=None):
    """The despun angular rates omega1..3 (rad/s) against time, into three axes (one Axes: all
    three, a run in one colour, omega1..3 in LINE_STYLES); returns them (or the one Axes)."""
    axes = _axes(ax, axes, 3, SIZES["rates"])
    shared = axes[0] is axes[1]
    for c in curves(trajectories):
        for i, panel in enumerate(axes):
            curve = _restyled(c, i) if shared else c
            _draw(panel, c.run.t, c.run.omega[:, i], curve, f"{c.label}: omega{i + 1}" if shared else None)
    for i, panel in enumerate(axes[:1] if shared else axes):
        panel.set(ylabel="despun rates omega [rad/s]" if shared else f"omega{i + 1} [rad/s]")
        panel.grid(alpha=0.3)
        low, high = panel.get_ylim()
        if high - low < 1e-9:  # a rate that stays zero: show it as zero, not as round-off
            panel.set_ylim(-1.0, 1.0)
    axes[0].legend(fontsize=8)
    axes[-1].set(xlabel="t [s]")
    return axes[0] if shared else axes


def error_panels(model: str = "rigid_body") -> tuple[tuple[str, str], ...]:
    """The errors figure's panels of a model's runs: (quantity, axis label) of its headline quantities."""
    known = measures(model)
    return tuple((q, known.quantities[q].axis_label()) for q in known.headline)


ERROR_PANELS = error_panels()  # the rigid body's


def drawn_pairs(solvers: set[str]) -> list[tuple[str, str]]:
    """The pairs the errors figure draws: every run against the gate reference (each curve one
    solver's own error, and the other references' disagreement with it, their floor), where the gate
    reference was run; else every compared pair. A state-time run against each further reference
    would draw its own error again, curve on curve: those pairs are in the tables, not the figure."""
    pairs = [(a, b) for a, b in comparison_pairs() if a in solvers and b in solvers]
    _, gate_ref = gate_pair()
    against_gate = [(a, b) for a, b in pairs if b == gate_ref]
    return against_gate or pairs


def plot_errors(trajectories, ax=None, *, axes=None):
    """Errors between the compared runs against time, log scale, one axis per quantity of
    ERROR_PANELS (one Axes: all of them, a pair in one colour, the quantities in LINE_STYLES);
    returns the axes. Each run is compared with each run of the solver it is compared against
    (:func:`drawn_pairs`), on common rows; a pair's curve is drawn in its run's colour."""
    drawn = curves(trajectories)
    panels = error_panels(drawn[0].run.model) if drawn else ERROR_PANELS
    axes = _axes(ax, axes, len(panels), SIZES["errors"])
    shared = len(axes) > 1 and axes[0] is axes[1]
    for a, b in drawn_pairs({c.run.solver for c in drawn}):
        for ca in (c for c in drawn if c.run.solver == a):
            for cb in (c for c in drawn if c.run.solver == b):
                target, reference = on_common_rows(ca.run, cb.run)
                series = error_series(target, reference, tuple(q for q, _ in panels))
                for i, (panel, (q, label_q)) in enumerate(zip(axes, panels, strict=True)):
                    text = f"{ca.label} vs {cb.label}" + (f": {label_q}" if shared else "")
                    style = (_restyled(ca, i) if shared else ca).style
                    panel.semilogy(target.t, np.maximum(np.abs(series[q][0]), 1e-17), label=text,
                                   **{**style, "lw": 0.9})  # fmt: skip
    for panel, (_, ylabel) in zip(axes[:1] if shared else axes, panels, strict=False):
        panel.set(ylabel="error" if shared else ylabel)
        panel.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    axes[-1].set(xlabel="t [s]")
    return axes[0] if shared else axes


def adapted(run) -> bool:
    """Whether ``run`` solved on a mesh adapted to a tolerance (its run.json has the element lengths)."""
    return bool((run.info or {}).get("adaptivity", {}).get("element_lengths"))


def plot_mesh(trajectories, ax=None, *, axes=None):
    """Element length (s) against time of every adapted run (``[statetime] tolerance``), with the pulse
    times (each run's pre-pulse rows) marked along the bottom; returns the Axes."""
    (ax,) = _axes(ax, axes, 1, SIZES["mesh"])
    for c in curves(trajectories):
        if not adapted(c.run):
            continue
        runs = np.array(c.run.info["adaptivity"]["element_lengths"], dtype=float)
        starts, lengths, counts = runs.T
        ends = starts + lengths * counts
        t = np.column_stack((starts, ends)).ravel()
        ax.plot(t, np.repeat(lengths, 2), **{**c.style, "label": f"{c.label}: {int(counts.sum())} elements"})
        pulses = c.run.t[c.run.side < 0]
        ax.plot(pulses, np.full(len(pulses), lengths.min() / 1.6), "|", color="0.4", ms=6)
    ax.set(xlabel="t [s]", ylabel="element length h [s]", yscale="log")
    ax.grid(alpha=0.3, which="both")
    _legend(ax)  # none: no run was adapted
    return ax


def save_figure(fig, path: Path) -> Path:
    """Lay out and write ``fig`` (PNG at DPI, or any format matplotlib knows from ``path``'s suffix),
    and close it, if pyplot manages it; returns ``path``."""
    fig.tight_layout()
    path = Path(path)
    write_atomic(path, lambda p: fig.savefig(p, dpi=DPI, format=path.suffix.lstrip(".") or "png"))
    if fig.canvas.manager is not None:  # made by pyplot, which is then already imported
        import matplotlib.pyplot as plt

        plt.close(fig)
    return path


PLOTS = {"states": plot_states, "height": plot_height, "velocity_drag": plot_velocity_drag, "rates": plot_rates,
         "errors": plot_errors, "mesh": plot_mesh}  # fmt: skip
PANELS = {"height": 1, "velocity_drag": 2, "rates": 3, "errors": len(ERROR_PANELS), "mesh": 1}
RIGID_FIGURES = ("height", "velocity_drag", "rates")  # the rigid body's state figures; another model's: "states"


def _panels(key: str, runs: list) -> int:
    """The panels of figure ``key`` for ``runs`` (of one model): a model's fields, its headline errors."""
    model = runs[0].model if runs else "rigid_body"
    if key == "states":
        return max(len(runs[0].layout.fields), 1) if runs else 1
    if key == "errors":
        return len(error_panels(model))
    return PANELS[key]


def write_figure(key: str, trajectories, directory: Path) -> Path:
    """Draw figure ``key`` of FIGURES on a new Figure and write it in every format of FORMATS;
    returns the PNG's path (the SVG beside it)."""
    runs = [c.run for c in curves(trajectories)]
    panels = _panels(key, runs)
    size = SIZES[key]
    if key in ("states", "errors") and panels != PANELS.get(key):  # a model's own panels: as many as it has
        size = (size[0], 1.0 + 2.2 * panels)
    fig = Figure(figsize=size)
    PLOTS[key](trajectories, ax=fig.subplots(panels, 1, sharex=True))
    fig.tight_layout()
    for fmt in FORMATS:
        write_atomic(directory / f"{key}.{fmt}", lambda p, fmt=fmt: fig.savefig(p, dpi=DPI, format=fmt))
    return directory / f"{key}.{FORMATS[0]}"


def scenario_figures(trajectories: dict, directory: Path) -> dict[str, Path]:
    """Write every figure of a scenario page (PNG and SVG); only converged runs are drawn."""
    runs = {name: tr for name, tr in trajectories.items() if tr.ok}
    if not runs:
        return {}
    directory.mkdir(parents=True, exist_ok=True)
    rigid = all(run.rigid for run in runs.values())
    shown = {"errors": len(runs) > 1, "mesh": any(adapted(run) for run in runs.values()), "states": not rigid,
             **dict.fromkeys(RIGID_FIGURES, rigid)}  # fmt: skip
    keys = [key for key in FIGURES if shown.get(key, True)]
    return {key: write_figure(key, runs, directory) for key in keys}
