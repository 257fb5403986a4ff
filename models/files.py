"""Shipped data and atomic file writing: the lowest layer every package may use.

Every file the toolkit writes goes through a temporary name in the same folder
(unique to the writer) and an ``os.replace``, so an interrupted run never leaves a
half-written file under its final name, and two writers of one file never trip over
each other's temporary.

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> write_json(d / "x.json", {"a": 1})
>>> (d / "x.json").read_text()
'{\\n  "a": 1\\n}\\n'
"""
from __future__ import annotations

import itertools
import json
import os
from pathlib import Path

import numpy as np

__all__ = ["DATA_DIR", "InputWarning", "toolkit_version", "creation_date", "atomic_write_text", "atomic_write_bytes", "write_json", "save_figure", "figure_problems", "safe_filename",
           "UnsafeName", "WriteError", "atomic_write", "end_line", "end_row_count", "decimals"]

#: Folder with the shipped data (gravity fields, GPS almanac, SLR stations, example jobs).
DATA_DIR = Path(__file__).resolve().parents[1] / "data"
_SERIAL = itertools.count(1)


class InputWarning(UserWarning):
    """An input that is accepted but not as it should be (a file without its end record): the command
    line prints it as one line, ``od COMMAND: warning: ...``."""


class UnsafeName(ValueError):
    """A name that cannot become part of a file name without leaving its folder."""


def safe_filename(name, what: str = "name") -> str:
    """``name`` as one file-name component: refused if it is empty, absolute, holds a path separator,
    starts with a dot (``..``, hidden files) or holds control characters; blanks become underscores.

    >>> safe_filename("GRACE A")
    'GRACE_A'
    >>> safe_filename("../../x", "satellite name")
    Traceback (most recent call last):
    ...
    models.files.UnsafeName: satellite name '../../x' cannot be used in a file name: it holds a path separator
    """
    text = str(name)
    bad = None
    if not text.strip():
        bad = "it is empty"
    elif "/" in text or "\\" in text or os.sep in text:
        bad = "it holds a path separator"
    elif text.startswith("."):
        bad = "it starts with a dot"
    elif any(ord(ch) < 32 or ord(ch) == 127 for ch in text):
        bad = "it holds control characters"
    elif os.path.isabs(text):
        bad = "it is an absolute path"
    if bad:
        raise UnsafeName(f"{what} {text!r} cannot be used in a file name: {bad}")
    return "_".join(text.split())


def end_line(rows: int) -> str:
    """The last line of the toolkit's own text tables: their row count, so that lost lines are seen."""
    return f"# end: {rows} rows"


def end_row_count(line: str, where: str):
    """The row count of an :func:`end_line` (None if ``line`` is not one); ValueError naming ``where``."""
    if not line.startswith("# end: "):
        return None
    try:
        return int(line.split()[2])
    except (IndexError, ValueError):
        raise ValueError(f"{where}: malformed end line {line.strip()!r}") from None


def decimals(token: str):
    """Digits after the decimal point of a fixed-point number (None for an exponent or an integer):
    a column written with fixed decimals shows a number cut short at the end of a line.

    >>> decimals("12.345000"), decimals("1.2E-03"), decimals("7")
    (6, None, None)
    """
    return len(token.split(".", 1)[1]) if "." in token and "e" not in token.lower() else None


class WriteError(OSError):
    """A file could not be written; the message names the path (a full disk, a folder without write
    permission).  No temporary file is left behind."""


def _temporary(path: Path) -> Path:
    """A temporary name beside ``path``, unique to this process and call (two writers never share one)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{next(_SERIAL)}.tmp")


def atomic_write(path, write):
    """``write(temporary_path)``, then the temporary renamed into place: the one atomic write of the
    toolkit (a unique temporary in the same folder).  On failure the temporary is removed and a
    :class:`WriteError` names ``path``."""
    path = Path(path)
    tmp = _temporary(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise WriteError(exc.errno, f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if tmp.exists():
            try:
                tmp.unlink()
            except OSError:
                pass


def atomic_write_text(path, text: str):
    atomic_write(path, lambda tmp: tmp.write_text(text))


def atomic_write_bytes(path, data: bytes):
    atomic_write(path, lambda tmp: tmp.write_bytes(data))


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


def _categorical(axis) -> bool:
    """An axis whose ticks are not plain numbers (named: methods, stations; or none at all): it needs
    no unit.  Numbered axes are the ones with matplotlib's scalar or logarithmic tick formatters."""
    from matplotlib.ticker import LogFormatter, ScalarFormatter
    return not isinstance(axis.get_major_formatter(), (ScalarFormatter, LogFormatter))


def figure_problems(fig) -> list:
    """What a reader would miss in a figure: no title (a figure title or a panel's), a panel with data
    whose axes carry no label, or a label without its unit in brackets (``[m]``, ``[-]``; an axis of
    named ticks needs none; a panel sharing its x axis with a labelled one is labelled), several
    labelled curves without a legend (another panel's legend of the same series serves), or several
    curves none of which is labelled.  ``save_figure``
    checks every figure with it when ``ODKIT_FIGURE_AUDIT`` is set (the test suite sets it)."""
    def titled(ax):
        return any(ax.get_title(loc).strip() for loc in ("center", "left", "right"))

    out = []
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>" and ax.axison]
    has_title = (fig._suptitle is not None and bool(fig._suptitle.get_text().strip())) or any(map(titled, panels))
    if panels and not has_title:
        out.append("no title")
    fig_legend = bool(fig.legends)
    # a legend serves the stacked panels that show the same series
    legends = [{t.get_text() for t in ax.get_legend().get_texts()} for ax in panels if ax.get_legend() is not None]
    for k, ax in enumerate(panels):
        curves = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1]
        if not (curves or ax.collections or ax.images or ax.patches):
            continue
        where = f"panel {k + 1}" + (f" ({ax.get_title()!r})" if ax.get_title() else "")
        shared = ax.get_shared_x_axes().get_siblings(ax)
        if not any(a.get_xlabel().strip() for a in shared):
            out.append(f"{where}: no x-axis label")
        if not ax.get_ylabel().strip():
            out.append(f"{where}: no y-axis label")
        for axis, label in (("x", next((a.get_xlabel() for a in shared if a.get_xlabel().strip()), "")),
                            ("y", ax.get_ylabel())):
            if label.strip() and "[" not in label and not _categorical(getattr(ax, f"{axis}axis")):
                out.append(f"{where}: the {axis}-axis label {label!r} gives no unit ([unit], or [-] for none)")
        labelled = [a for a in curves + list(ax.collections) if not str(a.get_label()).startswith("_")]
        served = any({str(a.get_label()) for a in labelled} <= names for names in legends)
        if len(labelled) > 1 and ax.get_legend() is None and not fig_legend and not served:
            out.append(f"{where}: {len(labelled)} labelled curves but no legend")
        if len(curves) > 1 and not labelled and ax.get_legend() is None and not fig_legend:
            out.append(f"{where}: {len(curves)} curves, none labelled")
    return out


def save_figure(fig, path, dpi=110):
    """Write a matplotlib figure as PNG atomically and close it."""
    import matplotlib.pyplot as plt
    if os.environ.get("ODKIT_FIGURE_AUDIT"):
        problems = figure_problems(fig)
        if problems:
            plt.close(fig)
            raise ValueError(f"figure {Path(path).name}: " + "; ".join(problems))
    try:
        atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png"))
    finally:
        plt.close(fig)


def toolkit_version() -> str:
    """The installed distribution's version (setup.cfg's ``version``); '0+unknown' for a source tree
    that is not installed."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("odkit")
    except PackageNotFoundError:
        return "0+unknown"


def creation_date() -> str:
    """The current UTC time to the second, ISO: the CREATION_DATE of the CCSDS files written."""
    import datetime
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
