"""The one compilation setting of every compiled kernel (numba, cached on disk: no compiler on the user's machine).

``fastmath`` allows fused multiply-adds, ignores the sign of zero and allows
reciprocal arithmetic; it never assumes finite values, so NaN and infinity
still propagate and the checks on them hold.  The interpreted version of a
compiled function is its ``py_func``.

The disk cache is keyed by the sources of every compiled module of this package together
(:data:`SOURCE_DIGEST`): numba's own check looks only at the file of the function it
loads, so a kernel that inlines a changed force term from another file would
otherwise be loaded stale.  A compiled module of a higher layer (the drag-free study's
loop) is covered by numba's own check of its file and by this digest of everything it
inlines from ``models``; the layering test holds it to calling nothing compiled from
another file of its own layer.  Each digest has its own cache folder (under
``.numba-cache/`` beside the packages, or the user's cache folder when that is not
writable); the folders of older digests are removed.  ``NUMBA_CACHE_DIR`` set by the
user wins.

>>> from models.frames import geodetic_point
>>> compiled = geodetic_point(6878137.0, 0.0, 0.0)
>>> compiled == geodetic_point.py_func(6878137.0, 0.0, 0.0)
True
"""
import hashlib
import os
import shutil
from pathlib import Path

__all__ = ["kernel_jit", "SOURCE_DIGEST"]

_ROOT = Path(__file__).resolve().parents[1]
#: the package whose modules hold the compiled functions other modules inline
_PACKAGES = ("models",)


def _digest() -> str:
    h = hashlib.sha256()
    for pkg in _PACKAGES:
        for p in sorted((_ROOT / pkg).rglob("*.py")):
            try:
                data = p.read_bytes()
            except OSError:
                continue
            if b"kernel_jit" in data or b"numba" in data:
                h.update(p.relative_to(_ROOT).as_posix().encode())
                h.update(data)
    return h.hexdigest()[:16]


SOURCE_DIGEST = _digest()


def _cache_dir() -> str:
    for base in (_ROOT / ".numba-cache", Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "odkit-numba"):
        try:
            base.mkdir(parents=True, exist_ok=True)
            probe = base / f".probe-{os.getpid()}"
            probe.touch()
            probe.unlink()
        except OSError:
            continue
        for old in base.iterdir():
            if old.is_dir() and old.name != SOURCE_DIGEST:
                shutil.rmtree(old, ignore_errors=True)
        return str(base / SOURCE_DIGEST)
    return ""


if "NUMBA_CACHE_DIR" not in os.environ:
    _dir = _cache_dir()
    if _dir:
        os.environ["NUMBA_CACHE_DIR"] = _dir

import numba  # noqa: E402 - after the cache folder is set

if os.environ.get("NUMBA_CACHE_DIR") and numba.config.CACHE_DIR != os.environ["NUMBA_CACHE_DIR"]:
    numba.config.reload_config()

kernel_jit = numba.njit(cache=True, fastmath={"contract", "nsz", "arcp"}, error_model="numpy")
