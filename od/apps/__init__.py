"""The application floor: every study on one skeleton (:mod:`od.apps.study`).

* ``od simulate`` -- :mod:`od.apps.simulate`; ``od tle fit`` -- :mod:`od.apps.tle`;
* ``od calibrate``, ``od campaign`` -- :mod:`od.apps.calibration`;
* ``od formation`` -- :mod:`od.apps.formation`; ``od grm`` -- :mod:`od.apps.grm`;
* ``od dragfree`` -- :mod:`od.apps.dragfree`; ``od fit`` -- :mod:`od.apps.fit`.

>>> from od.apps.simulate import load_simulate_job
>>> load_simulate_job().satellites[0].name
'GRACE-A'
"""
__all__ = ["study", "simulate", "tle", "calibration", "formation", "grm", "dragfree", "fit"]
