"""The Solution every estimator returns, with the same meaning of every field.

``values`` are the estimated parameters (``parameters``, named ``names``) at the time ``epoch``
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

``message`` says why when ``converged`` is False.  ``row_sigma`` are the measurement rows' sigmas,
``sigma_of(parameter)`` a parameter's formal sigma.

A Solution is asked by Parameter -- the handles a study holds (``model.component(Drag).cd``, a burn's
``parameters``) -- or by name; it is frozen: no field is assigned after an estimator returns it
(an estimator that refines another's solution builds its own with ``dataclasses.replace``).

>>> import numpy as np
>>> from models.parameters import Parameter
>>> cd = Parameter("drag.Cd", 2.0, estimated=True)
>>> s = Solution(estimator="demo", epoch=0.0, names=["drag.Cd"], parameters=[cd], values=np.array([2.1]),
...              apriori=np.array([2.0]), covariance=np.array([[0.04]]), t=np.zeros(2),
...              kinds=np.array(["a", "a"], object), postfit=np.array([0.1, -0.1]), row_sigma=np.ones(2),
...              edited=np.zeros(2, bool), converged=True)
>>> s.value(cd), round(s.sigma_of(cd), 3)
(2.1, 0.2)
"""
from __future__ import annotations

import dataclasses

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Solution", "NIS_BAND", "MAX_EDITED_FRACTION", "MAX_WEIGHTED_RMS", "residual_verdict"]

#: band of the median NIS per row inside which a filter counts as consistent
NIS_BAND = (0.2, 5.0)
#: a filter that edits more than this fraction of the rows has not converged
MAX_EDITED_FRACTION = 0.2
#: a settled fit whose kept residuals are more than this many times their sigmas (RMS) has not
#: converged to an answer: the model, the a-priori or the data weights do not fit the data
MAX_WEIGHTED_RMS = 10.0


def residual_verdict(weighted_rms: float, limit: float | None = MAX_WEIGHTED_RMS, what: str = "the iteration settled") -> str:
    """Why a settled fit is not converged, or "": its kept residuals' RMS in units of their sigmas is
    above ``limit`` (None: not judged), or not a number.

    >>> residual_verdict(1.1)
    ''
    >>> residual_verdict(171.0)[:40]
    'the iteration settled, but the residuals'
    """
    if limit is None:
        return ""
    if not np.isfinite(weighted_rms):
        return f"{what}, but the residuals are not finite ({weighted_rms})"
    if weighted_rms > limit:
        return (f"{what}, but the residuals are {weighted_rms:.3g} times their sigmas (more than {limit:g}): the "
                "model, the a-priori sigmas or the data weights do not fit these data")
    return ""


@dataclass(kw_only=True, frozen=True)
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
    row_sigma: np.ndarray              #: the measurement rows' sigmas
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
    final_values: np.ndarray | None = None           #: filters: the estimate at the last epoch (``values`` order)
    weights: np.ndarray | None = None                #: factor graph: M-estimator weight per row
    history: list | None = None                      #: incremental solvers: the estimate after each block
    parameters: list | None = None                   #: the Parameters behind ``names`` (None: names only)
    local_values: np.ndarray | None = None           #: arc-wise estimators: each arc's own parameters
    termination: str = ""                            #: why the estimator stopped when it converged

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)
        if self.rows is None:
            put("rows", np.arange(len(self.kinds)))
        if self.other is None and self.measurements is not None:
            put("other", self.measurements.other)
        if self.cartesian_state is None and self.state_representation == "cartesian" and len(self.values) >= 6:
            put("cartesian_state", np.asarray(self.values[:6], float).copy())
            put("cartesian_covariance", np.asarray(self.covariance)[:6, :6].copy())
        if self.parameters is not None and len(self.parameters) != len(self.names):
            raise ValueError(f"{len(self.parameters)} parameters for {len(self.names)} names")

    def index(self, key) -> int:
        """The column of a Parameter (by identity) or of a name."""
        if isinstance(key, str):
            try:
                return self.names.index(key)
            except ValueError:
                raise KeyError(f"no estimated parameter {key!r}") from None
        for i, p in enumerate(self.parameters or ()):
            if p is key:
                return i
        raise KeyError(f"parameter {getattr(key, 'name', key)!r} is not estimated in this solution")

    def value(self, key) -> float:
        return float(self.values[self.index(key)])

    def sigma_of(self, key) -> float:
        i = self.index(key)
        return float(np.sqrt(self.covariance[i, i]))

    def values_of(self, keys) -> np.ndarray:
        """The estimates of several parameters (a burn's three dv components)."""
        return np.array([self.values[self.index(k)] for k in keys])

    def covariance_of(self, keys) -> np.ndarray:
        idx = [self.index(k) for k in keys]
        return np.asarray(self.covariance)[np.ix_(idx, idx)]

    def final_values_of(self, keys) -> np.ndarray:
        """Filters: the estimates of the parameters at the last epoch."""
        if self.final_values is None:
            return self.values_of(keys)
        return np.array([self.final_values[self.index(k)] for k in keys])

    def without_data(self) -> "Solution":
        """A copy without the trajectory and the measurements, small enough to send between processes;
        every estimate, covariance and residual is kept."""
        return dataclasses.replace(self, trajectory=None, measurements=None)

    def correlations(self):
        s = np.sqrt(np.diag(self.covariance))
        return self.covariance / np.outer(s, s)

    def statistics(self):
        """Per kind: count, edited, mean, RMS, std, normalised RMS, pre-fit RMS; and the chi-square."""
        from .statistics import kind_statistics
        return kind_statistics(self)
