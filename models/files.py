"""Shipped data and atomic file writing: the lowest layer every package may use.

Every file the toolkit writes goes through a temporary name in the same folder
and an ``os.replace``, so an interrupted run never leaves a half-written file
under its final name.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> write_json(d / "x.json", {"a": 1})
>>> (d / "x.json").read_text()
'{\\n  "a": 1\\n}\\n'
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

__all__ = ["DATA_DIR", "atomic_write_text", "atomic_write_bytes", "write_json", "save_figure"]

#: Folder with the shipped data (gravity fields, GPS almanac, SLR stations, example jobs).
DATA_DIR = Path(__file__).resolve().parents[1] / "data"


def atomic_write_text(path, text: str):
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def atomic_write_bytes(path, data: bytes):
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path, obj):
    atomic_write_text(path, json.dumps(obj, indent=2, default=_json_default) + "\n")


def save_figure(fig, path, dpi=110):
    """Write a matplotlib figure as PNG atomically and close it."""
    import matplotlib.pyplot as plt
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    os.replace(tmp, path)
