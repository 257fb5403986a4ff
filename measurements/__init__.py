"""Measurements: the container, bare geometric models by kind, modifiers, and the tracking simulator.

* :mod:`measurements.container` -- :class:`Measurements` (CSV, Parquet, CCSDS TDM);
* :mod:`measurements.geometry` -- GPS, SLR, navigation-fix and inter-satellite geometry with partials;
* :mod:`measurements.registry` -- the measurement model of each kind (one return type, :class:`Prediction`);
* :mod:`measurements.modifiers` -- troposphere, range biases, ambiguities, clocks, antenna offsets;
* :mod:`measurements.gps`, :mod:`measurements.slr` -- GPS constellations and SLR stations;
* :mod:`measurements.simulator` -- seeded simulation of tracking from trajectories.

>>> from measurements import model_for
>>> type(model_for("slr_range")).__name__
'SLRRange'
"""
from .container import KINDS, Measurements, MeasurementError
from .registry import MODELS, Prediction, model_for, register

__all__ = ["Measurements", "MeasurementError", "KINDS", "Prediction", "model_for", "register", "MODELS"]
