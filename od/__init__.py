"""Estimation and applications.

``od.estimation``: the Problem every estimator consumes, the estimators, the
Solution they return and its residual report.  ``od.apps``: job files and the
commands (``od simulate``, ``od calibrate``, ``od formation``, ``od tle fit``);
``od.cli`` is the command line.

>>> import od.estimation
>>> "Problem" in od.estimation.__all__
True
"""
__all__ = ["estimation", "apps", "cli", "__version__"]


from models.files import toolkit_version  # noqa: E402 (the version, below the docstring)

__version__ = toolkit_version()
