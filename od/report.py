"""Residual statistics for any estimator's Solution: JSON report and PNG scatter plots.

Per measurement kind, per transmitter/station: count, edited, mean, RMS, standard
deviation, normalised RMS; the fit's chi-square; a whiteness test (Ljung-Box
portmanteau statistic of the normalised residual series, in time order, per kind,
with its chi-square p-value); for filters the normalised innovation squared (NIS).
"""
from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from models.files import save_figure

from .output import write_json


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
    out = {"estimator": sol.estimator, "by_kind": sol.statistics()}
    used = ~sol.edited
    t = sol.extra.get("t")
    other = sol.extra.get("other")
    if other is None and "measurements" in sol.extra:
        other = sol.extra["measurements"].other
    white = {}
    for k in dict.fromkeys(sol.kinds):
        sel = (sol.kinds == k) & used
        z = sol.postfit[sel] / sol.sigma[sel]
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
    if "nis" in sol.extra:
        nis = np.asarray(sol.extra["nis"], float)
        out["nis"] = {"mean": float(np.nanmean(nis)), "median": float(np.nanmedian(nis)), "epochs": int(nis.size)}
    return out


def write_residual_report(sol, folder, tag, title=None, mark=None):
    """``<tag>_statistics.json`` and ``<tag>_residuals.png`` in ``folder``; ``mark``: a time to flag (a burn)."""
    stats = residual_statistics(sol)
    write_json(folder / f"{tag}_statistics.json", stats)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    kinds = list(dict.fromkeys(sol.kinds))
    fig, ax = plt.subplots(len(kinds), 1, figsize=(9, 2.6 * len(kinds) + 0.8), sharex=True, squeeze=False)
    t = sol.extra.get("t", np.arange(len(sol.kinds)))
    for a, k in zip(ax[:, 0], kinds):
        sel = sol.kinds == k
        unit, scale = ("cm", 100.0) if k in ("gps_phase", "slr_range") else ("m", 1.0)
        a.plot(t[sel & ~sol.edited] / 3600.0, sol.postfit[sel & ~sol.edited] * scale, ".", ms=1.5, label="used")
        if np.any(sel & sol.edited):
            a.plot(t[sel & sol.edited] / 3600.0, np.clip(sol.postfit[sel & sol.edited] * scale, -50, 50), "r.", ms=2,
                   label="edited (clipped)")
        if mark is not None:
            a.axvline(mark / 3600.0, color="r", lw=0.8)
        s = stats["by_kind"][k]
        a.set_ylabel(f"{k} [{unit}]")
        a.set_title(f"{k}: RMS {s['rms'] * scale:.2f} {unit}, {s['n']} used, {s['edited']} edited", fontsize=9)
        a.grid(alpha=0.3)
    ax[-1, 0].set_xlabel("time since epoch [h]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, folder / f"{tag}_residuals.png")
    return stats
