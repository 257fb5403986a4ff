"""ILRS file formats: CRD laser ranging data (v1 and v2), SINEX station coordinates and
eccentricities, CPF predictions.

Every reader names the file and line of what it cannot accept (:class:`IlrsFormatError`).

- :func:`read_crd`: sessions (``h1``-``h4`` headers, upper- or lower-case record ids), their
  configuration records (``c0``-``c3``, ``60``), normal points (``11``) and full-rate ranges (``10``),
  meteorological (``20``), calibration (``40``) and statistics (``50``) records.  Epochs are the
  seconds of day counted from the session's ``h4`` start date (a pass across midnight moves to the
  next day), in UTC;
- :func:`read_sinex`: ``SITE/ID``, ``SOLUTION/EPOCHS``, ``SOLUTION/ESTIMATE`` (positions STAX/Y/Z,
  velocities VELX/Y/Z) and ``SITE/ECCENTRICITY`` (UNE); :meth:`Stations.solution_at` picks the
  solution whose validity holds the epoch, :meth:`Stations.position_at` moves it by its velocity
  and adds the eccentricity;
- :func:`read_cpf`: record ``10`` Earth-fixed positions (MJD, seconds of day), interpolated by
  :meth:`Cpf.position_at`.
"""
from __future__ import annotations

from .cpf import Cpf, read_cpf
from .crd import EPOCH_EVENTS, CrdCalibration, CrdMeteo, CrdRange, CrdSession, read_crd
from .ilrs_base import IlrsFormatError
from .sinex import SinexSolution, Stations, read_sinex

__all__ = ["IlrsFormatError", "CrdSession", "CrdRange", "CrdMeteo", "CrdCalibration", "read_crd", "Stations",
           "SinexSolution", "read_sinex", "Cpf", "read_cpf", "EPOCH_EVENTS"]
