"""The residual report of any estimator's Solution: the statistics as JSON and PNG scatter plots.

Per measurement kind, per transmitter/station: count, edited, mean, RMS, standard
deviation, normalised RMS; the fit's chi-square; a whiteness test (Ljung-Box
portmanteau statistic of the normalised residual series, in time order, per kind,
with its chi-square p-value); for filters the normalised innovation squared (NIS).
"""
from __future__ import annotations

import numpy as np

from models.files import save_figure, write_json

from .statistics import residual_statistics


def write_residual_report(sol, folder, tag, title=None, mark=None):
    """``<tag>_statistics.json`` and ``<tag>_residuals.png`` in ``folder``; ``mark``: a time to flag (a burn)."""
    stats = residual_statistics(sol)
    write_json(folder / f"{tag}_statistics.json", stats)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    kinds = list(dict.fromkeys(sol.kinds))
    fig, ax = plt.subplots(len(kinds), 1, figsize=(9, 2.6 * len(kinds) + 0.8), sharex=True, squeeze=False)
    t = sol.t
    for a, k in zip(ax[:, 0], kinds):
        sel = sol.kinds == k
        unit, scale = ("cm", 100.0) if k in ("gps_phase", "slr_range") else ("m", 1.0)
        a.plot(t[sel & ~sol.edited] / 3600.0, sol.postfit[sel & ~sol.edited] * scale, ".", ms=1.5, label="used")
        if np.any(sel & sol.edited):
            a.plot(t[sel & sol.edited] / 3600.0, np.clip(sol.postfit[sel & sol.edited] * scale, -50, 50), "r.", ms=2,
                   label="edited (clipped)")
        if mark is not None:
            a.axvline(mark / 3600.0, color="r", lw=0.8, label="burn")
        if mark is not None or np.any(sel & sol.edited):
            a.legend(loc="upper right", fontsize=8, markerscale=4)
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
