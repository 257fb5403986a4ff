"""Figures of the studies: matplotlib on its file-only backend, and the atomic PNG writer.

>>> plt = pyplot()
>>> fig, ax = plt.subplots()
>>> plt.close(fig)
"""
from __future__ import annotations

from models.files import save_figure

__all__ = ["pyplot", "save_figure"]


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (jobs write PNGs; no display is needed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt
