"""Physical models shared by the simulator, the estimators and the SGP4 fitter.

Layers (imports point down only):

* leaves: ``constants``, ``files``, ``time``, ``frames``, ``elements``, ``parameters``,
  ``spaceweather``, ``gravity``, ``ephemeris``, ``tle``;
* ``atmosphere`` (density models), then ``forces`` (one module per force), then
  ``propagation`` (integrators, the compiled force kernel, trajectories).

The names below are importable from ``models`` directly (loaded on first use):

>>> from models import Epoch, load_field
>>> load_field("GGM05S", 10).degree
10
"""
from __future__ import annotations

import importlib

from .files import DATA_DIR

_FACADE = {
    "Epoch": "models.time",
    "GravityField": "models.gravity", "load_field": "models.gravity",
    "make_ephemeris": "models.ephemeris",
    "IAU2006Rotation": "models.frames", "ConstantRateRotation": "models.frames", "GMSTRotation": "models.frames",
    "make_rotation": "models.frames", "rtn_matrix": "models.frames", "to_rtn": "models.frames",
    "kepler_to_cartesian": "models.elements", "cartesian_to_kepler": "models.elements",
    "Parameter": "models.parameters", "ParameterSet": "models.parameters",
    "make_atmosphere": "models.atmosphere",
    "ForceModel": "models.forces", "EarthGravity": "models.forces", "ThirdBody": "models.forces",
    "Drag": "models.forces", "SolarRadiationPressure": "models.forces", "EmpiricalAcceleration": "models.forces",
    "FiniteBurn": "models.forces", "Spacecraft": "models.forces", "PointMass": "models.forces",
    "Propagator": "models.propagation", "Trajectory": "models.propagation", "SampledTrajectory": "models.propagation",
    "TLE": "models.tle",
}

__all__ = ["DATA_DIR"] + list(_FACADE)


def __getattr__(name):
    module = _FACADE.get(name)
    if module is None:
        raise AttributeError(f"module 'models' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
