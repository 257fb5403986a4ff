"""The one solve of normal equations every least-squares estimator uses: equilibrated Cholesky.

The columns of an orbit-determination normal matrix differ by many orders of magnitude (metres,
mm/s, drag coefficients, 1e-9 Stokes coefficients), so ``N`` is Jacobi-equilibrated (scaled to a
unit diagonal) before its Cholesky factorisation.  A singular or ill-conditioned system (condition
number of the equilibrated matrix above ``COND_LIMIT``) raises :class:`Unobservable`, naming the
parameters of its weakest direction.

>>> import numpy as np
>>> dx, cov, cond = solve_normal(np.array([[4.0, 0.0], [0.0, 1e-12]]), np.array([4.0, 1e-12]), ["a", "b"],
...                              covariance=True)
>>> np.round(dx, 9).tolist(), float(cov[1, 1])
([1.0, 1.0], 1000000000000.0)
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["solve_normal", "Unobservable", "COND_LIMIT"]

#: the condition number of the equilibrated normal matrix above which a system counts as unobservable
COND_LIMIT = 1e14


class Unobservable(np.linalg.LinAlgError):
    """The normal matrix is singular or ill-conditioned; ``names`` lists the culprits."""

    def __init__(self, names, detail):
        self.names = names
        super().__init__(f"normal matrix is singular or ill-conditioned ({detail}); unobservable or nearly so: "
                         + ", ".join(names))


def _culprits(Ns, names):
    evals, evecs = np.linalg.eigh(Ns)
    weak = evecs[:, np.argmin(evals)]
    out = [names[i] for i in np.argsort(-np.abs(weak))[:4] if abs(weak[i]) > 0.2]
    return out or [names[int(np.argmax(np.abs(weak)))]], evals


def solve_normal(N, b, names=None, *, covariance: bool = False, exact_condition: bool = False,
                 cond_limit: float = COND_LIMIT):
    """(dx, covariance N^-1 or None, condition number) of N dx = b.

    ``names``: the parameters' names, for the refusal; ``covariance``: also the inverse;
    ``exact_condition``: the condition number from the eigenvalues (default: the estimate from the
    Cholesky factor's diagonal, (max / min)^2)."""
    N = np.asarray(N, float)
    names = [f"p{i}" for i in range(N.shape[0])] if names is None else list(names)
    d = np.sqrt(np.diag(N))
    if np.any(d <= 0) or not np.all(np.isfinite(d)):
        raise Unobservable([names[i] for i in np.nonzero(~(d > 0))[0]], "zero diagonal")
    Ns = N / np.outer(d, d)
    try:
        cf = scipy.linalg.cho_factor(Ns, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        cf = None
    cond = None
    if cf is not None:
        diag = np.abs(np.diag(cf[0]))
        cond = float((diag.max() / diag.min()) ** 2)
    if cf is None or cond > cond_limit:
        culprits, evals = _culprits(Ns, names)
        raise Unobservable(culprits, f"condition number {evals.max() / max(evals.min(), 1e-300):.1e}")
    dx = scipy.linalg.cho_solve(cf, b / d, check_finite=False) / d
    cov = None
    if covariance:
        cov = scipy.linalg.cho_solve(cf, np.eye(N.shape[0]), check_finite=False) / np.outer(d, d)
        cov = 0.5 * (cov + cov.T)
    if exact_condition:
        ev = np.linalg.eigvalsh(Ns)
        cond = float(ev[-1] / ev[0])
    return dx, cov, cond
