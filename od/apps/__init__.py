"""Applications on the estimators: job files, ``od simulate``, ``od calibrate``, ``od formation``,
``od tle fit`` and the atomic run folders they write.

>>> from od.apps.jobs import load_job, DEFAULT_SIMULATE
>>> load_job(DEFAULT_SIMULATE).satellites[0].name
'GRACE-A'
"""
__all__ = ["jobs", "output", "simulate", "calibrate", "formation", "formation_job", "tle"]
