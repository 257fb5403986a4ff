"""Maneuver calibration (seed 001): the job, the simulated world, the three methods and the
no-calibration baseline, one case end to end, campaigns on Dask, and maneuver detection."""
from .job import (DEFAULT_CALIBRATE, ERROR_SOURCES, METHODS, Burn, Case, load_calibration_job, make_case)
from .methods import MethodResult, empirical_intervals, intervals_around, telemetry_dv, tsiolkovsky_dv
from .run import print_summary, run_calibration, run_case, run_method
from .scenario import Scenario, make_scenario

__all__ = ["DEFAULT_CALIBRATE", "ERROR_SOURCES", "METHODS", "Burn", "Case", "load_calibration_job", "make_case",
           "MethodResult", "empirical_intervals", "intervals_around", "run_method", "telemetry_dv",
           "tsiolkovsky_dv", "print_summary", "run_calibration", "run_case", "Scenario", "make_scenario"]
