"""Measurement models by kind: the bare geometric prediction every estimator uses.

A model's ``predict(ctx, traj, t, rows)`` returns a :class:`Prediction`: the
values, the partials with respect to the satellite state at the time tags
(N, 6) and an ``info`` dict (elevations, light times, what modifiers need).
``ctx`` is whatever holds the measurements and the shared objects (rotation,
GPS constellation, stations): an estimation Problem.  Corrections with
parameters of their own (clocks, ambiguities, biases, troposphere, antenna
offsets) are :mod:`measurements.modifiers` layered on top.

>>> sorted(MODELS)[:3]
['gps_code', 'gps_phase', 'nav_vx']
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import gps_range, navigation_solution, slr_geometry

__all__ = ["Prediction", "MeasurementModel", "GPSRange", "SLRRange", "NavigationFix", "MODELS", "register",
           "model_for", "NAV_KINDS"]

NAV_KINDS = ("nav_x", "nav_y", "nav_z", "nav_vx", "nav_vy", "nav_vz")


@dataclass
class Prediction:
    """value (N,), H (N, 6) w.r.t. the state at the time tags, and model-specific info."""
    value: np.ndarray
    H: np.ndarray
    info: dict = field(default_factory=dict)


class MeasurementModel:
    """Base class: ``kinds`` it predicts, ``predict(ctx, traj, t, rows) -> Prediction``."""
    kinds: tuple = ()

    def predict(self, ctx, traj, t, rows) -> Prediction:
        raise NotImplementedError


class GPSRange(MeasurementModel):
    """Light-time range from the GPS satellite (``other`` = PRN) to the receiver; the clock and the
    ambiguity are modifiers.  An antenna offset modifier moves the receiver point (``ctx.antenna_rtn``)."""
    kinds = ("gps_code", "gps_phase")

    def predict(self, ctx, traj, t, rows):
        idx = np.array([ctx.gps.index(p) for p in ctx.measurements.other[rows]])
        g = gps_range(traj, ctx.gps, t, idx, ctx.antenna_rtn)
        return Prediction(g["rho"], g["H"], {"elevation": g["elevation"], "tau": g["tau"], "state": g["state"]})


class SLRRange(MeasurementModel):
    """Bare two-way laser range per station (``other`` = station code)."""
    kinds = ("slr_range",)

    def predict(self, ctx, traj, t, rows):
        m = ctx.measurements
        value = np.empty(t.size)
        H = np.zeros((t.size, 6))
        legs = []
        stations = m.other[rows]
        for st in dict.fromkeys(stations):
            j = np.nonzero(stations == st)[0]
            out = slr_geometry(traj, ctx.stations[st], ctx.rotation, t[j])
            value[j] = out["value"]
            H[j] = out["H"]
            legs.append((j, ctx.stations[st], out))
        return Prediction(value, H, {"stations": legs})


class NavigationFix(MeasurementModel):
    """GPS navigation solution components (ITRF position and velocity)."""
    kinds = NAV_KINDS

    def predict(self, ctx, traj, t, rows):
        kinds = ctx.measurements.kind[rows]
        value = np.empty(t.size)
        H = np.zeros((t.size, 6))
        vals, Hs = navigation_solution(traj, ctx.rotation, t, with_velocity=True)
        for c, kind in enumerate(NAV_KINDS):
            k = kinds == kind
            value[k] = vals[k, c]
            H[k] = Hs[k, c, :]
        return Prediction(value, H)


MODELS: dict[str, MeasurementModel] = {}


def register(model: MeasurementModel):
    """Make ``model`` the prediction of each of its kinds."""
    for kind in model.kinds:
        MODELS[kind] = model
    return model


def model_for(kind: str) -> MeasurementModel:
    try:
        return MODELS[kind]
    except KeyError:
        raise ValueError(f"no measurement model for kind {kind!r}; known: {', '.join(sorted(MODELS))}") from None


for _m in (GPSRange(), SLRRange(), NavigationFix()):
    register(_m)
