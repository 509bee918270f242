"""Matplotlib figures, one module per topic. Every function returns a
:class:`matplotlib.figure.Figure` (no pyplot state is kept) and saves it when given a path."""

from __future__ import annotations

import os
from pathlib import Path

from matplotlib.figure import Figure

__all__ = ["save_figure"]


def save_figure(figure: Figure, path: str | os.PathLike[str] | None, *, dpi: int = 130) -> Figure:
    """Save ``figure`` to ``path`` (PNG by its suffix) when a path is given; return it.

    The parent folder is created if needed.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike, optional
        Where to save it; ``None`` saves nothing.
    dpi : int
        Resolution (dots per inch).
    """
    if path is not None:
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(target, dpi=dpi, bbox_inches="tight")
    return figure
