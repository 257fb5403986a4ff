"""Propagation: integrators, the compiled force kernel, trajectories.

>>> import numpy as np
>>> from models.forces import ForceModel, PointMass
>>> from models.frames import ConstantRateRotation
>>> from models.time import Epoch
>>> from models.propagation import Propagator
>>> model = ForceModel([PointMass(3.986004415e14)], ConstantRateRotation(Epoch("2004-09-29T00:00:00"), 0.0))
>>> x0 = np.array([7e6, 0.0, 0.0, 0.0, 7546.05329, 0.0])
>>> traj = Propagator(model).propagate(x0, 600.0, variational=True)
>>> traj.stm(600.0).shape
(6, 6)
"""
from .kernel import CompiledForces
from .propagator import PropagationError, Propagator, VariationalRHS, default_max_step, propagate_together
from .trajectory import SampledTrajectory, Trajectory, UniformTrajectory

__all__ = ["Propagator", "PropagationError", "Trajectory", "SampledTrajectory", "CompiledForces", "UniformTrajectory",
           "VariationalRHS", "propagate_together", "default_max_step"]
