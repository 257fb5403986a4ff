"""Residual statistics of a Solution, the same for every estimator.

Per measurement kind: count, edited, mean, RMS, standard deviation, normalised
RMS and pre-fit RMS; the fit's chi-square with its degrees of freedom (the rows
used less the parameters, the eliminated epoch clocks included); a whiteness
test (Ljung-Box portmanteau statistic of the normalised residual series in time
order, with its chi-square p-value); per transmitter or station: count, mean,
RMS; for filters the normalised innovation squared (NIS).

>>> round(ljung_box(np.sin(np.arange(200.0)))[1], 6)
0.0
"""
from __future__ import annotations

import numpy as np
from scipy.stats import chi2

__all__ = ["kind_statistics", "residual_statistics", "ljung_box"]


def _nan_if_empty(fn, x):
    return float(fn(x)) if x.size else float("nan")


def kind_statistics(sol):
    """Per kind: n, edited, mean, rms, std, normalised_rms, prefit_rms (NaN without pre-fit); chi2."""
    out = {}
    used = ~sol.edited
    for k in dict.fromkeys(sol.kinds):
        m = (sol.kinds == k) & used
        r = sol.postfit[m]
        z = r / sol.row_sigma[m]
        pre = sol.prefit[m] if sol.prefit is not None else np.zeros(0)
        out[k] = {"n": int(m.sum()), "edited": int(((sol.kinds == k) & sol.edited).sum()),
                  "mean": _nan_if_empty(np.mean, r),
                  "rms": _nan_if_empty(lambda x: np.sqrt(np.mean(x ** 2)), r),
                  "std": _nan_if_empty(np.std, r),
                  "normalised_rms": _nan_if_empty(lambda x: np.sqrt(np.mean(x ** 2)), z),
                  "prefit_rms": _nan_if_empty(lambda x: np.sqrt(np.nanmean(x ** 2)), pre)}
    z = sol.postfit[used] / sol.row_sigma[used]
    dof = max(int(used.sum()) - len(sol.names) - int(sol.eliminated_parameters), 1)
    out["chi2"] = {"value": float(z @ z), "dof": dof, "normalised": float(z @ z / dof)}
    return out


def ljung_box(x, lags=10):
    """(Q, p-value) of the Ljung-Box test that x is white up to ``lags``."""
    x = np.asarray(x, float)
    x = x - x.mean()
    n = x.size
    if n <= lags + 1:
        return float("nan"), float("nan")
    den = np.sum(x * x)
    r = np.array([np.sum(x[k:] * x[:-k]) / den for k in range(1, lags + 1)])
    Q = n * (n + 2) * np.sum(r ** 2 / (n - np.arange(1, lags + 1)))
    return float(Q), float(chi2.sf(Q, lags))


def residual_statistics(sol, lags=10):
    """The full report: by kind, whiteness, by transmitter or station, NIS."""
    out = {"estimator": sol.estimator, "converged": bool(sol.converged), "message": sol.message,
           "by_kind": kind_statistics(sol)}
    used = ~sol.edited
    t = sol.t
    other = sol.other
    white = {}
    for k in dict.fromkeys(sol.kinds):
        sel = (sol.kinds == k) & used
        z = sol.postfit[sel] / sol.row_sigma[sel]
        if t is not None:
            z = z[np.argsort(t[sel], kind="stable")]
        Q, p = ljung_box(z, lags)
        white[k] = {"ljung_box_Q": Q, "lags": lags, "p_value": p}
    out["whiteness"] = white
    if other is not None:
        per = {}
        for k in dict.fromkeys(sol.kinds):
            for o in dict.fromkeys(other[sol.kinds == k]):
                sel = (sol.kinds == k) & (other == o) & used
                r = sol.postfit[sel]
                per[f"{k} {o}"] = {"n": int(sel.sum()), "mean": float(np.mean(r)) if r.size else float("nan"),
                                   "rms": float(np.sqrt(np.mean(r ** 2))) if r.size else float("nan")}
        out["by_transmitter_or_station"] = per
    if sol.nis is not None:
        nis = np.asarray(sol.nis, float)
        out["nis"] = {"mean": float(np.nanmean(nis)), "median": float(np.nanmedian(nis)), "epochs": int(nis.size)}
    return out
