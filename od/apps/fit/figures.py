"""Figures of ``od fit``: the range residuals per station, the fitted orbit minus the CPF (RTN)."""
from __future__ import annotations

from ..study.figures import pyplot, save_figure

__all__ = ["fit_figures"]


def fit_figures(folder, meas, res, edited, cmp_, ctx):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 4))
    t0 = ctx["epoch"]
    for k, code in enumerate(sorted(set(meas.other))):
        j = meas.other == code
        ax.plot(meas.t[j] / 3600.0, res[j] * 100, "o", ms=3, label=f"{code} {ctx['stations'][code].name}")
        je = j & edited
        if je.any():
            ax.plot(meas.t[je] / 3600.0, res[je] * 100, "kx", ms=5)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel(f"time from {t0.iso('UTC', 0)} UTC [h]")
    ax.set_ylabel("post-fit residual [cm]")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="station")   # beside the data
    ax.set_title("Laser-range residuals per station (x: edited)")
    fig.tight_layout()
    save_figure(fig, folder / "residuals.png")
    plt.close(fig)
    if cmp_ is not None:
        t, rtn = cmp_
        fig, ax = plt.subplots(figsize=(10, 4))
        for i, lab in enumerate(("radial", "along-track", "cross-track")):
            ax.plot(t / 3600.0, rtn[:, i], lw=1, label=lab)
        ax.set_xlabel(f"time from {t0.iso('UTC', 0)} UTC [h]")
        ax.set_ylabel("fit minus CPF [m]")
        ax.legend(fontsize=8)
        ax.set_title("Fitted orbit minus the ILRS prediction (CPF)")
        fig.tight_layout()
        save_figure(fig, folder / "cpf_rtn.png")
        plt.close(fig)
