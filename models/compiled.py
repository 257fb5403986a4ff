"""The one compilation setting of every compiled kernel (numba, cached on disk: no compiler on the user's machine).

``fastmath`` allows fused multiply-adds, ignores the sign of zero and allows
reciprocal arithmetic; it never assumes finite values, so NaN and infinity
still propagate and the checks on them hold.  The interpreted version of a
compiled function is its ``py_func``.

>>> @kernel_jit
... def twice(x):
...     return 2.0 * x
>>> twice(1.5), twice.py_func(1.5)
(3.0, 3.0)
"""
import numba

__all__ = ["kernel_jit"]

kernel_jit = numba.njit(cache=True, fastmath={"contract", "nsz", "arcp"}, error_model="numpy")
