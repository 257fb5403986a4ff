"""Independent readers for the CCSDS files the toolkit writes: ``ccsds-ndm`` (pure Python) and Orekit.

Orekit (through ``orekit-jpype``) is the strict one: it refuses a COMMENT where the standard allows
none, a missing mandatory keyword and a misplaced section.  It needs a Java 17 runtime; where there is
none, :func:`orekit_parse` raises ``pytest.skip``.

Orekit runs in a child process of its own (``python tests/strict_ccsds.py KIND FILE``): a JVM started
inside a test worker would deadlock the processes that worker forks later (the study runner's).  Its
data context is built there with no download: the UTC-TAI history from erfa's leap-second table, and
an Earth that is the GCRF origin (the files' CENTER_NAME; a parser needs no ephemeris).  The child
prints what Orekit read as JSON, in SI units as Orekit gives them.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

MONTHS = ["Jan.", "Feb.", "Mar.", "Apr.", "May ", "Jun.", "Jul.", "Aug.", "Sep.", "Oct.", "Nov.", "Dec."]


def ndm_parse(path):
    """The file through ccsds-ndm (the object tree of its NDM type); raises on a file it refuses."""
    from ccsds_ndm.ndm_io import NdmIo
    return NdmIo().from_path(str(path))


def orekit_parse(path, kind: str) -> dict:
    """What Orekit's CCSDS parser of ``kind`` ('oem', 'tdm', 'omm') reads from the file (a dict, see
    :func:`_summary`); AssertionError with Orekit's message when Orekit refuses it."""
    import pytest
    if shutil.which("java") is None:
        pytest.skip("no Java runtime: Orekit's check of the CCSDS files is skipped")
    pytest.importorskip("orekit_jpype")
    run = subprocess.run([sys.executable, __file__, kind, str(path)], capture_output=True, text=True, timeout=300)
    if run.returncode == 3:
        pytest.skip(f"the JVM does not start: {run.stderr.strip()[-300:]}")
    if run.returncode != 0:
        raise AssertionError(f"Orekit refuses {path}: {run.stdout.strip() or run.stderr.strip()[-2000:]}")
    return json.loads(run.stdout)


# ------------------------------------------------------------------ the child process
def _utc_tai_history(folder: Path):
    import erfa
    rows = [r for r in erfa.leap_seconds.get() if r[0] >= 1972]
    lines = []
    for k, (y, m, d) in enumerate(rows):
        end = f"{rows[k + 1][0]}  {MONTHS[rows[k + 1][1] - 1]}  1" if k + 1 < len(rows) else " " * 12
        lines.append(f" {y}  {MONTHS[m - 1]}  1 - {end}    {int(d)}s")
    (folder / "UTC-TAI.history").write_text("\n".join(lines) + "\n")


def _start_orekit():
    import orekit_jpype
    orekit_jpype.initVM()
    from java.io import File
    from jpype import JImplements, JOverride
    from org.hipparchus.geometry.euclidean.threed import Vector3D
    from org.orekit.bodies import CelestialBody, CelestialBodyFactory, CelestialBodyLoader
    from org.orekit.data import DataContext, DirectoryCrawler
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
    return folder


def _summary(kind: str, msg) -> dict:
    """The parts of Orekit's message object the tests check, as plain numbers and strings."""
    seg = msg.getSegments().get(0)
    if kind == "oem":
        coords = seg.getCoordinates()
        rows = []
        for k in range(coords.size()):
            p, v = coords.get(k).getPosition(), coords.get(k).getVelocity()
            rows.append([p.getX(), p.getY(), p.getZ(), v.getX(), v.getY(), v.getZ()])
        cov = []
        for c in seg.getData().getCovarianceMatrices():
            m = c.getCovarianceMatrix()
            cov.append([[m.getEntry(i, j) for j in range(6)] for i in range(6)])
        return {"object_name": str(seg.getMetadata().getObjectName()),
                "comments": int(seg.getMetadata().getComments().size()), "states": rows, "covariances": cov}
    if kind == "tdm":
        obs = seg.getData().getObservations()
        return {"observations": [float(obs.get(k).getMeasurement()) for k in range(obs.size())]}
    data = seg.getData()
    return {"object_name": str(seg.getMetadata().getObjectName()), "norad_id": int(data.getTLEBlock().getNoradID()),
            "mean_motion_rad_s": float(data.getKeplerianElementsBlock().getMeanMotion())}


def _child(kind: str, path: str) -> int:
    try:
        folder = _start_orekit()
    except Exception as exc:                                  # noqa: BLE001 (any JVM start failure)
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 3
    from java.io import File
    from org.orekit.data import DataSource
    from org.orekit.files.ccsds.ndm import ParserBuilder
    from org.orekit.utils import Constants
    parser = {"oem": lambda: ParserBuilder().buildOemParser(), "tdm": lambda: ParserBuilder().buildTdmParser(),
              "omm": lambda: ParserBuilder().withMu(Constants.WGS84_EARTH_MU).buildOmmParser()}[kind]()
    try:
        msg = parser.parseMessage(DataSource(File(path)))
        out = _summary(kind, msg)
    except Exception as exc:                                  # a Java exception, through JPype
        print(str(exc))
        return 1
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1], sys.argv[2]))
