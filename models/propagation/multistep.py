"""Fixed-step Adams-Bashforth-Moulton predictor-corrector (PECE, or PEC).

Order k: a k-step Adams-Bashforth predictor and a k-step Adams-Moulton
corrector (order k+1), one evaluation after each, as in the KSG class of
integrators the GRM study used (order 10, 4 s steps).  In PEC mode the
corrected point is not evaluated: the predicted point's derivative enters the
history, so a step costs one evaluation.  PEC is only stable up to order
:data:`PEC_MAX_ORDER` here: orders 9 and 10 diverge within hours on a 160 km orbit at 4 s.  The back-difference
history is started with DOP853 at tight tolerance (k-1 steps of size h) and
restarted after every switching time, where the dynamics are discontinuous.
A final partial step to land on the segment end is taken with DOP853.
"""
from __future__ import annotations

import functools

import numpy as np
from numpy.polynomial import polynomial as P

from .tableaux import N_STAGES, Step, dop853_step


#: the highest order whose PEC mode is stable on low orbits at the GRM study's 4 s step (measured)
PEC_MAX_ORDER = 8


def check_corrector(corrector: str, order: int) -> str:
    """"pece" or "pec" (lower case); refused: another word, or PEC above :data:`PEC_MAX_ORDER`."""
    c = str(corrector).lower()
    if c not in ("pece", "pec"):
        raise ValueError(f"corrector must be \"pece\" or \"pec\", got {corrector!r}")
    if c == "pec" and int(order) > PEC_MAX_ORDER:
        raise ValueError(f"the PEC corrector is unstable above order {PEC_MAX_ORDER} (got order {order}): "
                         f"use order <= {PEC_MAX_ORDER} or corrector \"pece\"")
    return c


@functools.lru_cache(maxsize=None)
def adams_coefficients(k: int):
    """(beta_AB, beta_AM): weights of f_n, f_{n-1}, ... (AB) and f_{n+1}, f_n, ... (AM)."""
    def weights(nodes):
        w = []
        for j, xj in enumerate(nodes):
            poly = np.array([1.0])
            for i, xi in enumerate(nodes):
                if i != j:
                    poly = P.polymul(poly, np.array([-xi, 1.0]) / (xj - xi))
            integ = P.polyint(poly)
            w.append(P.polyval(1.0, integ) - P.polyval(0.0, integ))
        return np.array(w)
    ab = weights([-float(j) for j in range(k)])
    am = weights([1.0 - j for j in range(k)])
    return ab, am


def propagate_abm(prop, rhs, y0, t_start, t_end, progress=None, segments=None):
    k = int(prop.order)
    if k < 2 or k > 16:
        raise ValueError("Adams-Bashforth-Moulton order must be within 2..16")
    ab, am = adams_coefficients(k)
    pec = check_corrector(getattr(prop, "corrector", "pece"), k) == "pec"
    h0 = float(prop.step)
    steps = []
    y = y0.copy()
    K = np.empty((N_STAGES + 1, y.size))

    def rk_step(t, y, f, h):
        # DOP853 with sub-steps: accurate start-up (each start-up step split in 4)
        sub = 4
        hs = h / sub
        yy, ff, tt = y, f, t
        for _ in range(sub):
            yy, ff, _ = dop853_step(rhs, tt, yy, ff, hs, K, None)
            tt += hs
        return yy, ff

    for a, b in (segments if segments is not None else prop._segments(t_start, t_end)):
        if hasattr(rhs, "segment_start"):
            y = rhs.segment_start(a, b, y)
        direction = 1.0 if b > a else -1.0
        h = direction * h0
        n_full = int(np.floor(abs(b - a) / h0 + 1e-9))
        t = a
        f = rhs(t, y)
        hist = [f]                       # f_n, f_{n-1}, ...
        for i in range(n_full):
            if len(hist) < k:
                y_new, f_new = rk_step(t, y, f, h)
            else:
                yp = y + h * sum(bj * fj for bj, fj in zip(ab, hist))
                fp = rhs(t + h, yp)
                y_new = y + h * (am[0] * fp + sum(bj * fj for bj, fj in zip(am[1:], hist[:k - 1])))
                f_new = fp if pec else rhs(t + h, y_new)
            steps.append(Step(t, h, y.copy(), y_new, f, f_new))
            t, y, f = t + h, y_new, f_new
            hist.insert(0, f)
            del hist[k:]
            if progress is not None:
                progress(t)
        rest = b - t
        if abs(rest) > 1e-9:
            y_new, f_new = rk_step(t, y, f, rest)
            steps.append(Step(t, rest, y.copy(), y_new, f, f_new))
            y = y_new
    if hasattr(rhs, "segment_end"):
        rhs.segment_end(t_end, y)
    return steps
