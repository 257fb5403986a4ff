"""The one compilation setting of every compiled kernel (numba, cached on disk: no compiler on the user's machine).

``fastmath`` allows fused multiply-adds, ignores the sign of zero and allows
reciprocal arithmetic; it never assumes finite values, so NaN and infinity
still propagate and the checks on them hold.  The interpreted version of a
compiled function is its ``py_func``.

>>> from models.frames import geodetic_point
>>> compiled = geodetic_point(6878137.0, 0.0, 0.0)
>>> compiled == geodetic_point.py_func(6878137.0, 0.0, 0.0)
True
"""
import numba

__all__ = ["kernel_jit"]

kernel_jit = numba.njit(cache=True, fastmath={"contract", "nsz", "arcp"}, error_model="numpy")
