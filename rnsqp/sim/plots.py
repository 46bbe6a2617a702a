"""What the scenarios' figures share: a figure with its axes, an axes' labels and grid, saving a PNG.

Matplotlib is imported when a figure is made (plotting is optional for a run); the figures are drawn with
its object API (no pyplot state), so they are safe in worker processes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["figure", "label", "save"]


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
