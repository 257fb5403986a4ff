"""Acceleration components and the ForceModel that sums them.

One module per force; each component's physics and partials are one compiled
term, called by the component's Python methods and by the propagation kernel
(see :mod:`models.forces.base`).

>>> import numpy as np
>>> from models.forces import ForceModel, EarthGravity, ThirdBody, Spacecraft
>>> from models.gravity import load_field
>>> from models.ephemeris import make_ephemeris
>>> from models.frames import IAU2006Rotation
>>> from models.time import Epoch
>>> epoch = Epoch("2004-09-29T00:00:00")
>>> model = ForceModel([EarthGravity(load_field("GGM05S", 20)), ThirdBody("sun")],
...                    IAU2006Rotation(epoch), make_ephemeris("de421", epoch))
>>> a, A_r, A_v, A_p = model.partials(0.0, np.array([6878137.0, 0.0, 0.0]), np.array([0.0, 0.0, 7612.0]))
>>> A_p.shape
(3, 0)
"""
from .base import CompiledComponent, Environment, ForceComponent, ForceModel, ReentryError, Spacecraft, mass_at
from .burns import FiniteBurn
from .drag import Drag
from .empirical import EmpiricalAcceleration
from .gravity import EarthGravity, PointMass
from .relativity import Relativity
from .srp import SolarRadiationPressure, shadow_function, shadow_geometry
from .third_body import ThirdBody
from .tides import SolidTides

__all__ = ["ForceModel", "ForceComponent", "CompiledComponent", "Environment", "Spacecraft", "ReentryError",
           "EarthGravity", "PointMass", "ThirdBody", "Drag", "SolarRadiationPressure", "EmpiricalAcceleration",
           "FiniteBurn", "Relativity", "SolidTides", "shadow_function", "shadow_geometry", "mass_at"]
