"""Figures of the static plots: a matplotlib Figure on an Agg canvas (no pyplot, so its global
state and any interactive backend stay untouched), saved atomically as PNG, SVG or PDF.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

SUFFIXES = (".png", ".svg", ".pdf")


def new_figure(width_in: float, height_in: float) -> Figure:
    """A constrained-layout :class:`~matplotlib.figure.Figure` on an Agg canvas (no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: float = 150) -> Path:
    """Save ``fig`` atomically as PNG, SVG or PDF (by suffix) at its exact size.

    The layout engine has already fitted everything inside the figure, so no ``bbox_inches``
    cropping is used and a PNG is exactly ``figsize × dpi`` pixels.
    """
    path = Path(path)
    fmt = path.suffix.lower()
    if fmt not in SUFFIXES:
        raise ValueError(f"{path}: figures are saved as {', '.join(SUFFIXES)}")
    fmt = fmt[1:]
    meta = {
        "png": {"Software": "motionsphere"},
        "svg": {"Date": None},
        "pdf": {"CreationDate": None, "Creator": "motionsphere"},
    }[fmt]
    from ..io.atomic import atomic_write

    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi, metadata=meta)
    return path

