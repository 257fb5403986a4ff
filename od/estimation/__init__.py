"""Estimators: each takes a :class:`Problem` and its ``solve()`` returns a :class:`Solution`.

* :class:`BatchLeastSquares`, :class:`SequentialLeastSquares` -- weighted least squares;
* :class:`ExtendedKalmanFilter` (with the RTS smoother), :class:`UnscentedNavigationFilter` -- filterpy;
* :class:`IteratedFilterSmoother` -- the EKF+RTS iterated from a far a-priori (sparse tracking);
* :class:`RobustSmoother` -- the gtsam factor graph (Levenberg-Marquardt or iSAM2);
* :class:`EphemerisFit` -- an orbit (and gravity coefficients) fitted to an ephemeris;
* :class:`DampedArcwiseLeastSquares` -- global and per-arc parameters (a gravity recovery);
* :class:`SGP4Fit` -- SGP4 mean elements from a Problem's GPS navigation fixes; :func:`fit_tle` and
  :func:`fit_trajectory` fit them to states (the result, a :class:`TLEFit`, is a Solution).

>>> import numpy as np
>>> from models.forces import ForceModel, PointMass
>>> from models.frames import ConstantRateRotation
>>> from models.time import Epoch
>>> from measurements.container import Measurements
>>> from od.estimation import Problem, BatchLeastSquares
>>> epoch = Epoch("2004-09-29T00:00:00")
>>> model = ForceModel([PointMass(3.986004415e14)], ConstantRateRotation(epoch, 0.0))
>>> x0 = np.array([7e6, 0.0, 0.0, 0.0, 7546.05329, 0.0])
>>> t = np.repeat(np.arange(0.0, 3000.0, 60.0), 3)
>>> truth = __import__("models.propagation", fromlist=["Propagator"]).Propagator(model).propagate(x0, 3001.0)
>>> kinds = np.tile(["nav_x", "nav_y", "nav_z"], t.size // 3)
>>> values = np.array([model.rotation.matrix(ti) @ truth.state(ti)[:3] for ti in t[::3]]).ravel()
>>> fixes = Measurements(epoch, t, kinds, values, np.ones(t.size), ["S"] * t.size, ["-"] * t.size)
>>> sol = BatchLeastSquares(Problem(model, x0 + [30.0, 0, 0, 0, 0, 0], fixes)).solve()
>>> bool(sol.converged), bool(np.abs(sol.values[:3] - x0[:3]).max() < 1e-3)
(True, True)
"""
from .arcwise import ArcNormals, DampedArcwiseLeastSquares, solve_arcwise
from .batch import BatchLeastSquares, SequentialLeastSquares, Unobservable
from .ekf import ExtendedKalmanFilter, FilterDiverged
from .ephemeris_fit import EphemerisFit, EphemerisProblem
from .factorgraph import RobustSmoother
from .iterated import IteratedFilterSmoother
from .normal import solve_normal
from .problem import Problem
from .report import write_residual_report
from .solution import Solution
from .statistics import residual_statistics
from .tlefit import FitError, SGP4Fit, TLEFit, fit_problem, fit_tle, fit_trajectory
from .ukf import UnscentedNavigationFilter

__all__ = ["Problem", "Solution", "BatchLeastSquares", "SequentialLeastSquares", "Unobservable",
           "ExtendedKalmanFilter", "FilterDiverged", "UnscentedNavigationFilter", "IteratedFilterSmoother",
           "RobustSmoother", "SGP4Fit", "EphemerisFit", "EphemerisProblem", "DampedArcwiseLeastSquares", "ArcNormals",
           "solve_arcwise", "solve_normal", "fit_tle", "fit_problem", "fit_trajectory", "TLEFit", "FitError",
           "residual_statistics", "write_residual_report"]
