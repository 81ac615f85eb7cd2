"""The project's figures: graded step responses (``stepcmd --plot``, ``paper-tables --plot``)
and a flight log's loop record (:mod:`tools.logplot`).

Pure functions: the data in, a PNG file (or a :class:`matplotlib.figure.Figure`) out.
matplotlib is the optional ``plot`` extra and is imported only inside the functions that
draw; figures are rendered by the Agg backend's canvas directly (no ``pyplot``, no global
figure state, no display needed).

Step figures (:func:`step_figure`) show one panel per axis, as the paper's Figures 10–13:
each law's response normalised to the step (1 = the step's full amplitude) against the
time since the step (s), the setpoint, and the specification's envelope (its upper bound
and lower segments, fractions of the step) when a spec is given. A law keeps its colour
in every panel and every figure (:func:`law_colour`); a figure of several panels has one
legend of the laws below them.

Box figures (:func:`box_figure`) show a campaign's metric distributions (:mod:`tools.campaign`):
one panel per metric and axis, one box per law.

Log figures (:func:`log_figure`) show, per chosen axis, the setpoint and the response
``y`` against log time (s; rad for roll, pitch and yaw, m up for z) and, below, the
control input ``u`` with the law terms the log carries (``ff``, ``p``, ``i``, ``d``,
``sf``: ``u = ff + p + i + d + sf``, axis input units), the ticks where the mixer
saturated shaded, and the log's events as vertical markers.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from fcu.laws import Law
from plant.axes import AXES

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from tools.grading import StepSpec

__all__ = ["TERM_NAMES", "BoxPanel", "Curve", "LoopSeries", "Panel", "StepLike", "box_figure", "law_colour",
           "log_figure", "save_png", "step_figure", "step_results_figure", "write_box_figure",
           "write_log_figure", "write_step_figure", "write_step_results"]

#: The law terms a loop record may carry, in the order they are drawn (``u`` is their sum).
TERM_NAMES: tuple[str, ...] = ("ff", "p", "i", "d", "sf")
#: What each term is, for the legend.
TERM_LABELS: Mapping[str, str] = {"ff": "ff (feed-forward F·r)", "p": "p (Kp·e)", "i": "i (integral)",
                                  "d": "d (derivative)", "sf": "sf (state feedback −K·x)"}
#: Unit of each axis's response in a log (the loop record's units).
AXIS_UNITS: Mapping[str, str] = {"roll": "rad", "pitch": "rad", "yaw": "rad", "z": "m, up"}
_LAW_LABELS: tuple[str, ...] = tuple(law.label for law in Law)
_AXIS_NAMES: tuple[str, ...] = tuple(str(a) for a in AXES)
_DPI = 100


def law_colour(label: str) -> str:
    """The colour of a law's curve (matplotlib's ``C0``…``C5`` in :class:`fcu.laws.Law` order;
    ``C7``, grey, for a label that is not a law's)."""
    return f"C{_LAW_LABELS.index(label)}" if label in _LAW_LABELS else "C7"


@dataclass(frozen=True)
class Curve:
    """One normalised step response.

    Attributes
    ----------
    label : str
        The legend entry (a law's label, ``PD2-LQR``, keeps that law's colour).
    t_s : ndarray
        Time since the step, s.
    y : ndarray
        Response relative to the pre-step value, divided by the step's amplitude.
    """

    label: str
    t_s: np.ndarray
    y: np.ndarray


@dataclass(frozen=True)
class Panel:
    """One panel of a step figure: its title, y-axis label and curves."""

    title: str
    curves: Sequence[Curve]
    ylabel: str = "response / step amplitude (1 = step)"


def _figure(width_in: float, height_in: float) -> Figure:
    """A new figure on an Agg canvas (imports matplotlib)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _panel_grid(n_panels: int, cols: int, size_in: Callable[[int, int], tuple[float, float]]
                ) -> tuple[Figure, list[Any]]:
    """A figure of a grid of ``cols`` columns for ``n_panels`` panels, row by row (at least one
    row), sized ``size_in(cols, rows)`` (width, height in inches): the panels' axes, in order;
    the grid's spare axes hidden."""
    rows = -(-max(n_panels, 1) // cols)
    fig = _figure(*size_in(cols, rows))
    grid = list(fig.subplots(rows, cols, squeeze=False).flat)
    for ax in grid[n_panels:]:
        ax.set_visible(False)
    return fig, grid[:n_panels]


def save_png(fig: Figure, path: Path) -> None:
    """Write ``fig`` to ``path`` as PNG (whatever the file name's suffix)."""
    fig.savefig(path, format="png")


def _draw_spec(ax: Axes, spec: StepSpec | None, t_end: float) -> None:
    """The setpoint (1) and the spec's envelope, fractions of the step, up to ``t_end`` s."""
    ax.plot([0.0, t_end], [1.0, 1.0], "k:", linewidth=0.8, label="setpoint")
    if spec is None:
        return
    ax.hlines(spec.upper_bound, 0.0, t_end, colors="r", linestyles="--", linewidth=0.8,
              label="spec envelope")
    for seg in spec.lower_envelope:
        ax.hlines(seg.y_min, max(seg.t0_s, 0.0), min(seg.t1_s, t_end), colors="r", linestyles="--",
                  linewidth=0.8)


def step_figure(panels: Sequence[Panel], *, spec: StepSpec | None = None, title: str = "",
                xlabel: str = "time since the step (s)") -> Figure:
    """A figure of step responses: one panel per entry of ``panels`` (in two columns when
    there are several), each with its curves, the setpoint and ``spec``'s envelope.

    One panel has its legend inside; several share one legend of every label below them.
    """
    cols = 1 if len(panels) <= 1 else 2
    fig, axes = _panel_grid(len(panels), cols, lambda c, r: (8.0 if c == 1 else 12.0,
                                                             5.0 if r == 1 else 3.6 * r + 0.8))
    for k, (ax, panel) in enumerate(zip(axes, panels, strict=True)):
        for c in panel.curves:
            ax.plot(c.t_s, c.y, label=c.label, color=law_colour(c.label), linewidth=1.2)
        t_end = max((float(c.t_s[-1]) for c in panel.curves if len(c.t_s)), default=1.0)
        _draw_spec(ax, spec, t_end)
        ax.set(title=panel.title, ylabel=panel.ylabel, xlim=(0.0, t_end))
        ax.grid(True, alpha=0.3)
        if k + cols >= len(panels):  # the lowest panel of its column
            ax.set_xlabel(xlabel)
    if title:
        fig.suptitle(title)
    if len(panels) == 1:
        axes[0].legend(loc="lower right")
    elif panels:
        labels: dict[str, Artist] = {}
        for ax in axes:
            for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
                labels.setdefault(label, handle)
        fig.legend(list(labels.values()), list(labels), loc="outside lower center", ncol=min(len(labels), 8))
    return fig


def write_step_figure(panels: Sequence[Panel], path: Path, *, spec: StepSpec | None = None,
                      title: str = "", xlabel: str = "time since the step (s)") -> None:
    """:func:`step_figure` written to ``path`` as PNG."""
    save_png(step_figure(panels, spec=spec, title=title, xlabel=xlabel), path)


class StepLike(Protocol):
    """What a step figure reads of a graded step (:class:`tools.stepcmd.StepResult`)."""

    @property
    def axis(self) -> str: ...
    @property
    def law(self) -> str: ...
    @property
    def amplitude(self) -> float: ...
    @property
    def t_s(self) -> np.ndarray: ...
    @property
    def y(self) -> np.ndarray: ...
    @property
    def passed(self) -> bool: ...


def _amplitude_text(axis: str, amplitudes: Iterable[float]) -> str:
    """``step 10°`` / ``step 1 m`` when the steps of a panel are all the same size."""
    values = {round(a, 12) for a in amplitudes}
    if len(values) != 1:
        return "steps of several sizes"
    (a,) = values
    return f"step {a:g} m" if axis == "z" else f"step {np.degrees(a):.4g}° ({a:.4g} rad)"


def step_results_figure(results: Sequence[StepLike], spec: StepSpec | None = None) -> Figure:
    """The figure of graded steps: one panel per axis stepped (roll, pitch, yaw, z order), each
    the responses of its laws divided by their amplitudes; a single step is one panel."""
    by_axis: dict[str, list[StepLike]] = {}
    for r in results:
        by_axis.setdefault(r.axis, []).append(r)
    order = [a for a in AXES if a in by_axis] + [a for a in by_axis if a not in AXES]
    panels = []
    for axis in order:
        steps = by_axis[axis]
        curves = [Curve(r.law, np.asarray(r.t_s, dtype=float), np.asarray(r.y, dtype=float) / r.amplitude)
                  for r in steps]
        what = _amplitude_text(axis, (r.amplitude for r in steps))
        if len(steps) == 1:
            verdict = "passed" if steps[0].passed else "FAILED"
            head = f"{axis} {steps[0].law}: {what}, {verdict} the spec"
        else:
            head = f"{axis}: {what}, {sum(r.passed for r in steps)} of {len(steps)} passed the spec"
        panels.append(Panel(head, curves))
    title = "stepcmd: graded step response" + ("s" if len(results) > 1 else "")
    return step_figure(panels, spec=spec, title=title)


def write_step_results(results: Sequence[StepLike], path: Path, spec: StepSpec | None = None) -> None:
    """:func:`step_results_figure` written to ``path`` as PNG."""
    save_png(step_results_figure(results, spec), path)


# ---------------------------------------------------------------------------- logs
@dataclass(frozen=True)
class LoopSeries:
    """A loop record's samples (the ``fcu_loop`` topic), columns in :data:`plant.axes.AXES` order.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Log time, s.
    setpoint, y, u : ndarray, shape (n, 4)
        Setpoint and response (rad; z m up) and control input (axis input units).
    terms : mapping of str to ndarray, shape (n, 4)
        The law terms the log carries (names of :data:`TERM_NAMES`; empty if none).
    saturated : ndarray of bool, shape (n,)
        The mixer saturated at that tick.
    events : sequence of (float, str)
        The log's messages: log time (s) and text.
    """

    t_s: np.ndarray
    setpoint: np.ndarray
    y: np.ndarray
    u: np.ndarray
    terms: Mapping[str, np.ndarray] = field(default_factory=dict)
    saturated: np.ndarray | None = None
    events: Sequence[tuple[float, str]] = ()


#: Longest series whose legends are placed where they hide the least (matplotlib's "best"
#: scans every point: seconds for a long log); a longer one's go to the upper right.
BEST_LEGEND_MAX_SAMPLES = 20_000
#: Events annotated with their text (later ones are markers only).
MAX_EVENT_LABELS = 30


def _draw_events(ax: Axes, events: Sequence[tuple[float, str]], *, text: bool) -> None:
    for k, (t, message) in enumerate(events):
        ax.axvline(t, color="0.4", linewidth=0.7, linestyle="-.", zorder=0)
        if text and k < MAX_EVENT_LABELS:
            ax.annotate(message[:40], (t, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", rotation=90, va="top", ha="left", fontsize=7,
                        color="0.3")


def log_figure(series: LoopSeries, axes: Sequence[str], *, title: str = "") -> Figure:
    """Per axis of ``axes`` (a column each): setpoint and y above, u and its terms below.

    A term that is 0 throughout for an axis (a part its law has not) is left out of that
    axis's panel; without terms in the log the lower panel shows ``u`` alone.
    """
    fig = _figure(max(6.0, 5.0 * len(axes)), 7.5)
    grid = fig.subplots(2, len(axes), squeeze=False, sharex=True)
    t = series.t_s
    for col, axis in enumerate(axes):
        k = _AXIS_NAMES.index(axis)
        top, bottom = grid[0, col], grid[1, col]
        top.plot(t, series.setpoint[:, k], "k--", linewidth=1.0, label="setpoint")
        top.plot(t, series.y[:, k], color="C0", linewidth=1.2, label="y")
        top.set(title=f"{axis}: setpoint and response", ylabel=f"{axis} ({AXIS_UNITS[axis]})")
        bottom.plot(t, series.u[:, k], color="k", linewidth=1.4, label="u")
        for n, name in enumerate(TERM_NAMES):
            values = series.terms.get(name)
            if values is not None and np.any(values[:, k] != 0.0):
                bottom.plot(t, values[:, k], color=f"C{n + 1}", linewidth=0.9, label=TERM_LABELS[name])
        if series.saturated is not None and np.any(series.saturated):
            bottom.fill_between(t, 0.0, 1.0, where=series.saturated, transform=bottom.get_xaxis_transform(),
                                color="r", alpha=0.12, step="post", label="mixer saturated")
        what = "u = ff + p + i + d + sf" if series.terms else "u (this log has no law terms)"
        bottom.set(title=f"{axis}: {what}", ylabel=f"{axis} input (axis input unit)", xlabel="log time (s)")
        for ax in (top, bottom):
            _draw_events(ax, series.events, text=ax is top)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="best" if len(t) <= BEST_LEGEND_MAX_SAMPLES else "upper right", fontsize=8)
        if len(t):
            top.set_xlim(float(t[0]), float(t[-1]) if t[-1] > t[0] else float(t[0]) + 1e-3)
    if title:
        fig.suptitle(title)
    return fig


def write_log_figure(series: LoopSeries, axes: Sequence[str], path: Path, *, title: str = "") -> None:
    """:func:`log_figure` written to ``path`` as PNG."""
    save_png(log_figure(series, axes, title=title), path)


@dataclass(frozen=True)
class BoxPanel:
    """One panel of a box-plot figure: its title and, per label (a law's), the values."""

    title: str
    values: Mapping[str, Sequence[float]]


def box_figure(panels: Sequence[BoxPanel], *, columns: int = 2, title: str = "") -> Figure:
    """A figure of box plots (a campaign's metric distributions): one panel per entry of
    ``panels`` in ``columns`` columns, one box per label (median, quartiles, whiskers to the
    5 % and 95 % quantiles, the flights beyond as points), in the label's law colour."""
    cols = max(1, min(columns, len(panels)))
    fig, axes = _panel_grid(len(panels), cols, lambda c, r: (3.4 * c + 0.6, 3.0 * r + 0.8))
    for ax, panel in zip(axes, panels, strict=True):
        labels = [label for label, v in panel.values.items() if len(v)]
        if labels:
            boxes = ax.boxplot([np.asarray(panel.values[label], dtype=float) for label in labels],
                               whis=(5.0, 95.0), patch_artist=True, flierprops={"markersize": 2.0},
                               medianprops={"color": "black"})
            for patch, label in zip(boxes["boxes"], labels, strict=True):
                patch.set_facecolor(law_colour(label))
                patch.set_alpha(0.6)
            ax.set_xticks(range(1, len(labels) + 1), labels, rotation=45, fontsize=7)
        ax.set_title(panel.title, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def write_box_figure(panels: Sequence[BoxPanel], path: Path, *, columns: int = 2, title: str = "") -> None:
    """:func:`box_figure` written to ``path`` as PNG."""
    save_png(box_figure(panels, columns=columns, title=title), path)
