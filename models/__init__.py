"""Physical models shared by the simulator, the estimators and the SGP4 fitter.

Sub-modules: ``constants``, ``time``, ``frames``, ``elements``, ``gravity``,
``atmosphere``, ``ephemeris``, ``forces``, ``parameters``, ``propagator``, ``tle``.
"""
from pathlib import Path

#: Folder with the shipped data (gravity fields, example jobs).
DATA_DIR = Path(__file__).resolve().parents[1] / "data"
