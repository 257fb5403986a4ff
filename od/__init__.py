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


def _version() -> str:
    """The installed distribution's version (setup.cfg's ``version``); a source tree not installed says so."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("odkit")
    except PackageNotFoundError:
        return "0+unknown"


__version__ = _version()
