"""Independent readers for the CCSDS files the toolkit writes: ``ccsds-ndm`` (pure Python) and Orekit.

Orekit (through ``orekit-jpype``) is the strict one: it refuses a COMMENT where the standard allows
none, a missing mandatory keyword and a misplaced section.  It needs a Java 17 runtime; where there is
none, :func:`orekit_parse` raises ``pytest.skip``.  Its data context is built here, with no download:
the UTC-TAI history from erfa's leap-second table, and an Earth that is the GCRF origin (the files'
CENTER_NAME; a parser needs no ephemeris).
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

MONTHS = ["Jan.", "Feb.", "Mar.", "Apr.", "May ", "Jun.", "Jul.", "Aug.", "Sep.", "Oct.", "Nov.", "Dec."]
_OREKIT = {}


def ndm_parse(path):
    """The file through ccsds-ndm (the object tree of its NDM type); raises on a file it refuses."""
    from ccsds_ndm.ndm_io import NdmIo
    return NdmIo().from_path(str(path))


def _utc_tai_history(folder: Path):
    import erfa
    rows = [r for r in erfa.leap_seconds.get() if r[0] >= 1972]
    lines = []
    for k, (y, m, d) in enumerate(rows):
        end = f"{rows[k + 1][0]}  {MONTHS[rows[k + 1][1] - 1]}  1" if k + 1 < len(rows) else " " * 12
        lines.append(f" {y}  {MONTHS[m - 1]}  1 - {end}    {int(d)}s")
    (folder / "UTC-TAI.history").write_text("\n".join(lines) + "\n")


def _orekit():
    if "parsers" in _OREKIT:
        return _OREKIT["parsers"]
    if shutil.which("java") is None:
        pytest.skip("no Java runtime: Orekit's check of the CCSDS files is skipped")
    orekit_jpype = pytest.importorskip("orekit_jpype")
    try:
        orekit_jpype.initVM()
    except Exception as exc:                                  # noqa: BLE001 (any JVM start failure)
        pytest.skip(f"the JVM does not start: {exc}")
    from java.io import File
    from jpype import JImplements, JOverride
    from org.hipparchus.geometry.euclidean.threed import Vector3D
    from org.orekit.bodies import CelestialBody, CelestialBodyFactory, CelestialBodyLoader
    from org.orekit.data import DataContext, DataSource, DirectoryCrawler
    from org.orekit.files.ccsds.ndm import ParserBuilder
    from org.orekit.frames import FramesFactory
    from org.orekit.utils import Constants, PVCoordinates, TimeStampedPVCoordinates

    folder = Path(tempfile.mkdtemp(prefix="orekit-data-"))
    _utc_tai_history(folder)
    ctx = DataContext.getDefault()
    ctx.getDataProvidersManager().addProvider(DirectoryCrawler(File(str(folder))))

    @JImplements(CelestialBody)
    class Earth:
        @JOverride
        def getInertiallyOrientedFrame(self):
            return FramesFactory.getGCRF()

        @JOverride
        def getBodyOrientedFrame(self):
            return FramesFactory.getGCRF()

        @JOverride
        def getName(self):
            return "Earth"

        @JOverride
        def getGM(self):
            return Constants.EIGEN5C_EARTH_MU

        @JOverride
        def getPVCoordinates(self, date, frame):
            return TimeStampedPVCoordinates(date, PVCoordinates.ZERO)

        @JOverride
        def getPosition(self, date, frame):
            return Vector3D.ZERO

    @JImplements(CelestialBodyLoader)
    class Loader:
        @JOverride
        def loadCelestialBody(self, name):
            return Earth()

    ctx.getCelestialBodies().addCelestialBodyLoader(CelestialBodyFactory.EARTH, Loader())
    _OREKIT["parsers"] = {"oem": lambda: ParserBuilder().buildOemParser(),
                          "tdm": lambda: ParserBuilder().buildTdmParser(),
                          "omm": lambda: ParserBuilder().withMu(Constants.WGS84_EARTH_MU).buildOmmParser(),
                          "source": lambda p: DataSource(File(str(p)))}
    return _OREKIT["parsers"]


def orekit_parse(path, kind: str):
    """The file through Orekit's CCSDS parser of ``kind`` ('oem', 'tdm', 'omm'); raises AssertionError
    with Orekit's message when Orekit refuses it."""
    parsers = _orekit()
    try:
        return parsers[kind]().parseMessage(parsers["source"](path))
    except Exception as exc:                                  # a Java exception, through JPype
        raise AssertionError(f"Orekit refuses {path}: {exc}") from None
