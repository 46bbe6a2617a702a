"""What the scenarios' figures share: a figure with its axes, an axes' labels and grid, saving a PNG, and the
comparison kind (:func:`by_controller`: one line per controller's run on the same axes, in the controllers'
colours, :data:`CONTROLLER_COLORS`).

Matplotlib is imported when a figure is made (plotting is optional for a run); the figures are drawn with
its object API (no pyplot state), so they are safe in worker processes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Collection, Mapping

__all__ = ["CONTROLLER_COLORS", "Series", "by_controller", "controller_style", "figure", "label", "save"]

# every comparison draws a controller in the same colour (the report's plots and the scenarios' figures)
CONTROLLER_COLORS = {"qp": "C0", "closed-form": "C2", "none": "C3", "osf": "C3", "qp-balance": "C1"}


def controller_style(name: str) -> dict:
    """Line style of controller ``name`` in a comparison: its colour, dashed for ``closed-form`` (drawn over
    ``qp``, which it matches to round-off)."""
    return {"color": CONTROLLER_COLORS.get(name), "ls": "--" if name == "closed-form" else "-"}


@dataclass(frozen=True)
class Series:
    """One signal drawn for each run of a comparison.

    ``y(log)``: the values (None: not drawn for that run); ``x``: a log key or ``x(log)`` (default the time
    ``t`` [s]); ``label``: with ``{c}`` for the controller's name; ``style``: matplotlib line properties over the
    controller's (:func:`controller_style`, or the ``styles`` given to :func:`by_controller`); ``controllers``:
    draw it for these only (None: every one).
    """

    y: Callable[[Mapping[str, Any]], Any]
    label: str = "{c}"
    style: Mapping[str, Any] = field(default_factory=dict)
    x: str | Callable[[Mapping[str, Any]], Any] = "t"
    controllers: Collection[str] | None = None


def by_controller(ax, logs: Mapping[str, Mapping[str, Any]], series: Series | list[Series],
                  styles: Mapping[str, Mapping[str, Any]] | None = None) -> int:
    """Draw the runs of several controllers on the same axes: for each ``logs`` entry (controller -> its log, in
    the order given) each of ``series`` in turn. ``styles``: controller -> line properties (default
    :func:`controller_style`). Returns the number of lines drawn."""
    drawn = 0
    for c, lg in logs.items():
        for s in [series] if isinstance(series, Series) else series:
            y = s.y(lg) if s.controllers is None or c in s.controllers else None
            if y is None:
                continue
            x = lg[s.x] if isinstance(s.x, str) else s.x(lg)
            style = controller_style(c) if styles is None else dict(styles.get(c, {}))
            ax.plot(x, y, label=s.label.format(c=c), **{**style, **s.style})
            drawn += 1
    return drawn


def figure(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, **subplots: Any):
    """(figure, axes): a constrained-layout figure of ``figsize`` [inch] with a grid of ``nrows`` x ``ncols``
    axes (``subplots``: e.g. ``sharex``; one axes alone is returned as it is, not in an array)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **subplots)


def label(ax, xlabel: str | None = None, ylabel: str | None = None, title: str | None = None,
          legend: float | None = None, **legend_kw: Any) -> None:
    """Set the axis labels and title that are given, a light grid, and (``legend``: its font size) a legend of
    the lines drawn so far (``legend_kw``: e.g. ``ncol``)."""
    if xlabel is not None:
        ax.set_xlabel(xlabel)
    if ylabel is not None:
        ax.set_ylabel(ylabel)
    if title is not None:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if legend is not None:
        ax.legend(fontsize=legend, **legend_kw)


def save(fig, path: str | Path, dpi: int) -> Path:
    """Write ``fig`` to ``path`` (its folder made if missing) at ``dpi``; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path
