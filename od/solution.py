"""The Solution every estimator returns, and the residual statistics report."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Solution:
    """Estimates, covariance, residuals and the iteration log of one estimation run.

    ``residuals`` holds, per measurement row used (``rows`` indexes the input
    Measurements): pre-fit (first iteration) and post-fit residuals [m or m/s],
    sigmas and the ``edited`` flags of the final iteration.
    """
    names: list
    values: np.ndarray
    apriori: np.ndarray
    covariance: np.ndarray
    rows: np.ndarray
    kinds: np.ndarray
    prefit: np.ndarray
    postfit: np.ndarray
    sigma: np.ndarray
    edited: np.ndarray
    iterations: list = field(default_factory=list)
    converged: bool = False
    message: str = ""
    estimator: str = "batch"
    trajectory: object = None
    extra: dict = field(default_factory=dict)

    def index(self, name):
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no estimated parameter {name!r}") from None

    def value(self, name):
        return float(self.values[self.index(name)])

    def sigma_of(self, name):
        i = self.index(name)
        return float(np.sqrt(self.covariance[i, i]))

    def correlations(self):
        s = np.sqrt(np.diag(self.covariance))
        return self.covariance / np.outer(s, s)

    def statistics(self):
        """Per kind: count, edited, mean, RMS, std of post-fit residuals, normalised RMS; chi-square."""
        out = {}
        used = ~self.edited
        for k in dict.fromkeys(self.kinds):
            m = (self.kinds == k) & used
            r = self.postfit[m]
            z = r / self.sigma[m]
            out[k] = {"n": int(m.sum()), "edited": int(((self.kinds == k) & self.edited).sum()),
                      "mean": float(np.mean(r)) if r.size else float("nan"),
                      "rms": float(np.sqrt(np.mean(r ** 2))) if r.size else float("nan"),
                      "std": float(np.std(r)) if r.size else float("nan"),
                      "normalised_rms": float(np.sqrt(np.mean(z ** 2))) if r.size else float("nan"),
                      "prefit_rms": float(np.sqrt(np.mean(self.prefit[m] ** 2))) if r.size else float("nan")}
        z = self.postfit[used] / self.sigma[used]
        # parameters eliminated during the solution (per-epoch clocks) use up degrees of freedom too
        dof = max(int(used.sum()) - len(self.names) - int(self.extra.get("eliminated_parameters", 0)), 1)
        out["chi2"] = {"value": float(z @ z), "dof": dof, "normalised": float(z @ z / dof)}
        return out
