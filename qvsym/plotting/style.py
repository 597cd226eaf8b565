"""Figure conventions shared by every plot of qvsym: one style, PNG or PDF by extension."""

from __future__ import annotations

from pathlib import Path

from qvsym.errors import InputError

__all__ = ["save_figure", "STYLE"]

STYLE = {"figure.dpi": 110, "savefig.dpi": 150, "axes.grid": True, "grid.alpha": 0.3,
         "axes.spines.top": False, "axes.spines.right": False, "legend.fontsize": "small",
         "font.size": 10}


def save_figure(fig, path, close=True):
    """Save ``fig`` (a Figure, or an Axes of it, as the plot methods return) to ``path``
    (.png, .pdf or .svg) atomically; close it afterwards. Returns the path."""
    import io

    import matplotlib.pyplot as plt

    from qvsym.atomic import write_bytes_atomic

    if not hasattr(fig, "savefig"):
        fig = fig.figure
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in ("png", "pdf", "svg"):
        raise InputError(f"figure file {path} must end in .png, .pdf or .svg")
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, bbox_inches="tight", metadata=None if fmt != "png" else {"Software": None})
    write_bytes_atomic(path, buf.getvalue())
    if close:
        plt.close(fig)
    return path
