"""The CCSDS files the toolkit writes (OEM with covariance, TDM, OMM in KVN and XML) read by independent
strict parsers, and the foreign CSV ephemerides ``od tle fit`` takes."""
import numpy as np
import pytest

from measurements.container import Measurements
from models.omm import OMMError, read_element_sets, read_omm, write_omm_kvn, write_omm_xml
from models.time import Epoch
from models.tle import TLE
from od.apps.study.ephemeris_files import read_ephemeris_table, write_ephemeris_csv, write_oem
from strict_ccsds import ndm_parse, orekit_parse

EPOCH = Epoch("2022-01-07T00:00:00", "UTC")
ISS = ("1 25544U 98067A   04273.50000000  .00016717  00000-0  10270-3 0  9008",
       "2 25544  51.6416 247.4627 0006703 130.5360 325.0288 15.72125391 12345")


def _states(n=20):
    t = np.arange(n) * 60.0
    w = 2 * np.pi / 5800.0
    r = 7.0e6
    x = np.column_stack([r * np.cos(w * t), r * np.sin(w * t), 0 * t, -r * w * np.sin(w * t), r * w * np.cos(w * t), 0 * t])
    return t, x


def _refused(path, text, reader, error, match):
    """``text`` written to ``path`` is refused by ``reader`` with ``error`` matching ``match``."""
    path.write_text(text)
    with pytest.raises(error, match=match):
        reader(path)


def _covariance():
    a = np.random.default_rng(3).normal(size=(6, 6)) * np.array([10, 10, 10, 0.01, 0.01, 0.01])
    return a @ a.T


def test_oem_with_comments_and_covariance_passes_orekit_and_ccsds_ndm(tmp_path):
    t, x = _states()
    P = _covariance()
    path = tmp_path / "orbit.oem"
    write_oem(path, EPOCH, t, x, "S3A", comments=["od fit: a test", "second comment"], covariance=[(0.0, P)])
    ndm_parse(path)
    oem = orekit_parse(path, "oem")
    assert oem["object_name"] == "S3A" and oem["comments"] == 2
    assert len(oem["states"]) == len(t)
    assert np.allclose(oem["states"][3][:3], x[3, :3], atol=1e-3)        # km with 9 decimals: mm
    assert len(oem["covariances"]) == 1
    assert np.allclose(oem["covariances"][0], P, rtol=1e-6, atol=0)      # Orekit: SI units


def test_oem_comment_out_of_place_is_refused_by_orekit(tmp_path):
    """The guard itself: a COMMENT after OBJECT_NAME, as the writer once put it, fails the check."""
    t, x = _states()
    path = tmp_path / "orbit.oem"
    write_oem(path, EPOCH, t, x, "S3A", comments=["a comment"])
    lines = path.read_text().splitlines()
    k = lines.index("COMMENT a comment")
    lines.insert(k + 1, lines.pop(k))                      # after OBJECT_NAME
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(AssertionError, match="COMMENT"):
        orekit_parse(path, "oem")


def test_tdm_passes_orekit_and_reads_back(tmp_path):
    n = 6
    m = Measurements(EPOCH, t=np.arange(n) * 10.0, kind=np.array(["slr_range"] * n), value=7.0e6 + np.arange(n),
                     sigma=np.full(n, 0.01), sat=np.array(["S3A"] * n), other=np.array(["7090"] * n),
                     arc=np.zeros(n, int), flag=np.zeros(n, int))
    path = tmp_path / "m.tdm"
    m.to_tdm(path)
    assert "CREATION_DATE = " in path.read_text()
    ndm_parse(path)
    obs = orekit_parse(path, "tdm")["observations"]
    assert len(obs) == n and obs[2] == pytest.approx(7.0e6 + 2, abs=1e-6)
    back = Measurements.from_tdm(path, EPOCH, sigma=0.01)
    assert np.allclose(back.value, m.value, atol=1e-9) and list(back.kind) == ["slr_range"] * n


@pytest.mark.parametrize("satnum", [25544, 412345, 270_000_001])
@pytest.mark.parametrize("fmt", ["kvn", "xml"])
def test_omm_round_trip_through_orekit_ccsds_ndm_and_sgp4(tmp_path, satnum, fmt):
    """The elements of a TLE as OMM: Orekit, ccsds-ndm and the sgp4 package read them; a catalogue
    number past the TLE's five columns is kept, and SGP4 gives the same state as from the TLE."""
    tle = TLE.from_lines(*ISS, name="ISS (ZARYA)").with_(satnum=satnum)
    path = tmp_path / ("e.omm" if fmt == "kvn" else "e.xml")
    (write_omm_kvn if fmt == "kvn" else write_omm_xml)(path, tle, comments=["fitted"])
    ndm_parse(path)
    omm = orekit_parse(path, "omm")
    assert omm["norad_id"] == satnum
    assert omm["mean_motion_rad_s"] == pytest.approx(tle.mean_motion * 2 * np.pi / 86400.0, rel=1e-9)
    back = read_omm(path)[0]
    assert back == tle
    assert read_element_sets(path) == [tle]
    if fmt == "xml":
        from sgp4 import omm as sgp4_omm
        with open(path) as fh:
            fields = next(sgp4_omm.parse_xml(fh))
        assert int(fields["NORAD_CAT_ID"]) == satnum and float(fields["MEAN_MOTION"]) == tle.mean_motion
    from models.tle import SGP4
    ref = TLE.from_lines(*ISS)
    r1, _ = SGP4(back).teme(ref.epoch + 3600.0)
    r0, _ = SGP4(ref).teme(ref.epoch + 3600.0)
    assert np.abs(r1 - r0).max() < 1e-3                    # metres: the same element set


def test_malformed_omm_names_line_and_keyword(tmp_path):
    tle = TLE.from_lines(*ISS)
    path = tmp_path / "e.omm"
    write_omm_kvn(path, tle)
    lines = path.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("ECCENTRICITY"))
    bad = lines.copy()
    bad[k] = "ECCENTRICITY = 1.5"
    _refused(tmp_path / "b.omm", "\n".join(bad) + "\n", read_omm, OMMError, rf"b.omm:{k + 1}: ECCENTRICITY")
    bad = [ln for ln in lines if not ln.startswith("MEAN_MOTION =")]
    _refused(tmp_path / "c.omm", "\n".join(bad) + "\n", read_omm, OMMError, "c.omm: keyword MEAN_MOTION is missing")
    _refused(tmp_path / "d.xml", "<omm><body><segment><data>", read_omm, OMMError, r"d.xml:1: not well-formed")


def test_foreign_csv_ephemerides(tmp_path):
    """A CSV without the toolkit's end line is read with a note that truncation cannot be checked; a
    foreign one with UTC strings and km columns (as Orekit or GMAT export) gives the same states; the
    end line, where present, still catches lost rows."""
    t, x = _states()
    write_ephemeris_csv(tmp_path / "a.csv", EPOCH, t, x, "S")
    ours = read_ephemeris_table(tmp_path / "a.csv")
    assert ours["notes"] == [] and ours["name"] == "S"
    text = (tmp_path / "a.csv").read_text().splitlines()
    (tmp_path / "b.csv").write_text("\n".join(text[:-1]) + "\n")              # the end line gone
    b = read_ephemeris_table(tmp_path / "b.csv")
    assert len(b["notes"]) == 1 and "truncated" in b["notes"][0]
    assert np.allclose(b["states"], x) and np.allclose(b["t"], t)
    utc = (EPOCH + t).iso("UTC", 3)
    rows = ["Epoch (UTC),X_km,Y_km,Z_km,VX_km_s,VY_km_s,VZ_km_s".replace("Epoch (UTC)", "utc")]
    rows += [f"{u}Z," + ",".join(f"{v / 1e3:.9f}" for v in s) for u, s in zip(utc, x)]
    (tmp_path / "orekit.csv").write_text("\n".join(rows) + "\n")
    f = read_ephemeris_table(tmp_path / "orekit.csv")
    assert abs(f["epoch"] - EPOCH) < 1e-6 and np.allclose(f["t"], t, atol=1e-6)
    assert np.allclose(f["states"], x, atol=1e-5) and len(f["notes"]) == 1
    gmat = ["time,x_km,y_km,z_km,vx_km_s,vy_km_s,vz_km_s"]
    gmat += ["07 Jan 2022 00:%02d:00.000," % (k) + ",".join(f"{v / 1e3:.9f}" for v in s) for k, s in enumerate(x)]
    (tmp_path / "gmat.csv").write_text("\n".join(gmat) + "\n")
    g = read_ephemeris_table(tmp_path / "gmat.csv")
    assert np.allclose(g["t"], t, atol=1e-6)
    del text[4]                                            # a row lost, the end line kept
    _refused(tmp_path / "c.csv", "\n".join(text) + "\n", read_ephemeris_table, ValueError, "end line says 20")
    _refused(tmp_path / "d.csv", "a,b,c\n1,2,3\n", read_ephemeris_table, ValueError, r"d.csv:1: no state columns")


def test_oem_covariance_reads_back(tmp_path):
    from od.apps.study.ephemeris_files import read_oem
    t, x = _states()
    P = _covariance()
    write_oem(tmp_path / "o.oem", EPOCH, t, x, "S", covariance=[(60.0, P)])
    _, back, meta = read_oem(tmp_path / "o.oem")
    assert np.allclose(back, x, atol=1e-6)
    (when, Q), = meta["covariance"]
    assert when.startswith("2022-01-07T00:01:00") and np.allclose(Q, P, rtol=1e-6)
