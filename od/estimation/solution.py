"""The Solution every estimator returns, with the same meaning of every field.

``values`` are the estimated parameters (``names``) at the time ``epoch``
(seconds past the problem's epoch): the epoch state for batch least squares, the
smoothers and the factor graph, the last filtered state for a filter run without
a smoother.  Residuals are per measurement row of the problem (``rows`` index
``measurements``): ``prefit`` are the signed residuals before the update (the
first iteration of a batch, the innovations of a filter, the starting point of a
factor graph) or None, ``postfit`` the signed residuals of the solution.
``converged`` is computed by the estimator, never set by hand:

* batch and sequential least squares -- the Gauss-Newton corrections fell below
  the tolerance with a stable set of edited rows;
* extended and unscented Kalman filters -- the filter ran to the end without a
  divergence stop, its median normalised innovation squared (NIS per row) lies in
  [``NIS_BAND[0]``, ``NIS_BAND[1]``] and it edited less than ``MAX_EDITED_FRACTION``
  of the rows (a filter that is confidently wrong has a NIS far from 1);
* factor graph -- Levenberg-Marquardt stopped on its error tolerance before the
  iteration limit (iSAM2: the estimate stopped moving);
* SGP4 fit -- the Gauss-Newton step fell below the tolerance.

``message`` says why when ``converged`` is False.

>>> import numpy as np
>>> s = Solution(estimator="demo", epoch=0.0, names=["x"], values=np.array([1.0]), apriori=np.array([0.0]),
...              covariance=np.array([[4.0]]), t=np.zeros(2), kinds=np.array(["a", "a"], object),
...              postfit=np.array([0.1, -0.1]), sigma=np.ones(2), edited=np.zeros(2, bool), converged=True)
>>> s.sigma_of("x")
2.0
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Solution", "NIS_BAND", "MAX_EDITED_FRACTION"]

#: band of the median NIS per row inside which a filter counts as consistent
NIS_BAND = (0.2, 5.0)
#: a filter that edits more than this fraction of the rows has not converged
MAX_EDITED_FRACTION = 0.2


@dataclass(kw_only=True)
class Solution:
    estimator: str
    epoch: float
    names: list
    values: np.ndarray
    apriori: np.ndarray
    covariance: np.ndarray
    t: np.ndarray                      #: time tags of the residual rows [s past the epoch of the problem]
    kinds: np.ndarray
    postfit: np.ndarray
    sigma: np.ndarray
    edited: np.ndarray
    converged: bool
    message: str = ""
    prefit: np.ndarray | None = None
    rows: np.ndarray | None = None
    other: np.ndarray | None = None    #: transmitter PRN or station code per row
    measurements: object = None
    trajectory: object = None
    iterations: list = field(default_factory=list)
    eliminated_parameters: int = 0     #: parameters solved for but not reported (epoch clocks)
    state_representation: str = "cartesian"
    cartesian_state: np.ndarray | None = None        #: the epoch state in Cartesian GCRF
    cartesian_covariance: np.ndarray | None = None
    nis: np.ndarray | None = None                    #: filters: NIS per row, per epoch
    epoch_times: np.ndarray | None = None            #: filters: the epochs of the state history
    epoch_states: np.ndarray | None = None           #: filters: the (smoothed) state at those epochs
    final_parameters: dict | None = None             #: filters: parameter values at the last epoch
    weights: np.ndarray | None = None                #: factor graph: M-estimator weight per row
    history: list | None = None                      #: incremental solvers: the estimate after each block

    def __post_init__(self):
        if self.rows is None:
            self.rows = np.arange(len(self.kinds))
        if self.other is None and self.measurements is not None:
            self.other = self.measurements.other
        if self.cartesian_state is None and self.state_representation == "cartesian" and len(self.values) >= 6:
            self.cartesian_state = np.asarray(self.values[:6], float).copy()
            self.cartesian_covariance = np.asarray(self.covariance)[:6, :6].copy()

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
        """Per kind: count, edited, mean, RMS, std, normalised RMS, pre-fit RMS; and the chi-square."""
        from .statistics import kind_statistics
        return kind_statistics(self)
