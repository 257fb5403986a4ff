"""ILRS readers on the real LAGEOS-2 files (CRD normal points, SLRF2014 SINEX, eccentricities, CPF)
and on malformed copies: every refusal names its line."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from measurements.ilrs import IlrsFormatError, read_cpf, read_crd, read_sinex
from models.files import DATA_DIR
from models.time import Epoch

D = DATA_DIR / "slr" / "lageos2-2016"
CRD = D / "lageos2_20160214.npt"
SNX = D / "SLRF2014_POS+VEL_2030.0_200428.snx"
ECC = D / "ecc_une.snx"
CPF = D / "lageos2_cpf_160213_5441.sgf"


@pytest.fixture(scope="module")
def stations():
    s = read_sinex(SNX)
    return read_sinex(ECC, s)


def test_all_95_normal_points_in_11_passes(stations):
    sessions = read_crd(CRD, stations=stations.solutions.keys())
    assert len(sessions) == 11
    counts = {}
    for s in sessions:
        counts[s.station_id] = counts.get(s.station_id, 0) + len(s.ranges)
        assert s.range_type == 2 and s.data_type == 1 and s.target_name == "lageos2"
        assert all(r.kind == "normal point" and r.epoch_event == 2 for r in s.ranges)
        assert s.meteo, s.station_id                              # every pass has its meteorology
        assert all(not r.epoch < s.start and not s.end < r.epoch for r in s.ranges)
    assert counts == {"7090": 37, "7119": 27, "7825": 17, "7941": 14}
    stl = [s for s in sessions if s.station_id == "7825"]        # the upper-case records
    assert stl[0].wavelength_nm(stl[0].ranges[0].config) == pytest.approx(532.1)
    first = min(r.epoch for s in sessions for r in s.ranges)
    assert first.iso("UTC", 0) == "2016-02-11T13:29:37"
    r = sessions[0].ranges[0]
    assert r.time_of_flight == pytest.approx(0.039237325685) and r.bin_rms_ps == 57.0 and r.n_ranges == 94
    assert 5.8e6 < r.time_of_flight * 299792458.0 / 2 < 6.0e6     # LAGEOS-2 at ~5,900 km slant range


def test_station_positions_move_with_their_velocities(stations):
    ep = Epoch("2016-02-13T00:00:00")
    s = stations.solution_at("7090", ep)
    years = (ep - s.ref_epoch) / (365.25 * 86400)
    assert years == pytest.approx(6.11, abs=0.01)
    p0 = stations.position_at("7090", ep, eccentricity=False)
    assert np.allclose(p0, s.r + s.v * years, atol=1e-9)
    assert np.linalg.norm(p0 - s.r) == pytest.approx(np.linalg.norm(s.v) * years)
    up, north, east = stations.eccentricity_at("7090", ep)
    assert (up, north, east) == (3.1827, -0.0064, 0.0194)
    p = stations.position_at("7090", ep)
    assert np.linalg.norm(p) - np.linalg.norm(p0) == pytest.approx(3.1827, abs=0.01)   # up is up
    assert stations.sites["7941"]["name"].startswith("Matera")


def test_station_missing_or_without_valid_solution_is_refused(stations):
    with pytest.raises(IlrsFormatError, match="station 9999: no position"):
        stations.position_at("9999", Epoch("2016-02-13T00:00:00"))
    with pytest.raises(IlrsFormatError, match=r"station 7941: no SINEX solution valid at 1995-01-01T00:00:00"):
        stations.position_at("7941", Epoch("1995-01-01T00:00:00"))


def test_cpf_positions_and_interpolation():
    cpf = read_cpf(CPF)
    assert cpf.target == "lageos2" and cpf.step == 300.0 and cpf.t.size == 288
    assert np.allclose(cpf.position_at(cpf.t[5:8]), cpf.r_itrf[5:8], atol=1e-6)
    # every other node dropped: the interpolant of the rest reproduces them to centimetres (the error
    # falls as the step to the 11th power: at the file's own 300 s, far below a millimetre)
    half = type(cpf)(cpf.target, cpf.provider, cpf.ilrs_id, cpf.epoch, cpf.t[::2], cpf.r_itrf[::2], 600.0)
    mid = cpf.t[11:-11:2]
    err = np.linalg.norm(half.position_at(mid) - cpf.r_itrf[11:-11:2], axis=1)
    assert err.max() < 0.1
    assert 12.1e6 < np.linalg.norm(cpf.r_itrf, axis=1).mean() < 12.3e6      # LAGEOS-2: a = 12,163 km
    with pytest.raises(ValueError, match="outside the prediction"):
        cpf.position_at([-600.0])


def _broken(tmp_path, edit):
    lines = CRD.read_text().splitlines()
    lines = edit(lines)
    p = tmp_path / "bad.npt"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize("edit, message", [
    (lambda L: L[:11] + [L[11].split()[0] + " " + " ".join(L[11].split()[1:9])] + L[12:],
     r"bad\.npt:12: record '11' has 8 fields, CRD v1 expects 11-12"),
    (lambda L: L[:11] + [L[11].replace("0.039237325685", "0.0392x7325685")] + L[12:], r"bad\.npt:12: the time of flight is not a number"),
    (lambda L: L[:3] + [L[11]] + L[3:], r"bad\.npt:4: record '11' before its session's h4 header"),
    (lambda L: L[:1] + [L[1].replace("7090", "9990")] + L[2:], r"bad\.npt:2: unknown station id 9990"),
    (lambda L: L[:11] + [L[11].replace(" std 2 ", " std 9 ")] + L[12:], r"bad\.npt:12: epoch event 9"),
    (lambda L: L[:10] + [L[10].replace("983.70", "98.370")] + L[11:], r"bad\.npt:11: meteorological values out of range"),
    (lambda L: ["h4 1 2016 2 13 13 42 16 2016 2 13 14 6 46 0 0 0 0 1 0 2 0"] + L, r"bad\.npt:1: record 'h4' before the h1"),
    (lambda L: L[:3] + [L[3].replace(" 2 13 13 ", " 2 33 13 ")] + L[4:], r"bad\.npt:4: the session start is not a date"),
])
def test_malformed_crd_names_the_line(tmp_path, stations, edit, message):
    with pytest.raises(IlrsFormatError, match=message):
        read_crd(_broken(tmp_path, edit), stations=stations.solutions.keys())


def test_a_pass_across_midnight_moves_to_the_next_day(tmp_path):
    text = CRD.read_text().splitlines()[:36]
    text[3] = "h4  1 2016  2 13 23 50 00 2016  2 14  0 10 00  0 0 0 0 1 0 2 0"
    out = []
    for line in text:
        if line.startswith(("11 ", "20 ", "40 ")):
            tok = line.split()
            sod = float(tok[1]) - 49000.0 + 85700.0          # 23:48 ... 00:16
            tok[1] = f"{sod % 86400.0:.6f}"
            line = " ".join(tok)
        out.append(line)
    p = tmp_path / "midnight.npt"
    p.write_text("\n".join(out) + "\n")
    (s,) = read_crd(p)
    days = {r.epoch.iso("UTC", 0)[:10] for r in s.ranges}
    assert days == {"2016-02-13", "2016-02-14"}
    t = np.array([(r.epoch - s.ranges[0].epoch) for r in s.ranges])
    assert np.all(np.diff(t) > 0)


def test_malformed_sinex_names_the_line(tmp_path):
    lines = SNX.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if " STAX   7090" in line)
    bad = lines[:k] + [lines[k].replace("-.238900753398029E+07", "-.2389OO753398029E+07")] + lines[k + 1:]
    p = tmp_path / "bad.snx"
    p.write_text("\n".join(bad) + "\n")
    with pytest.raises(IlrsFormatError, match=rf"bad\.snx:{k + 1}: the STAX estimate is not a number"):
        read_sinex(p)
    j = next(i for i, line in enumerate(lines) if line.startswith("-SOLUTION/EPOCHS"))
    p.write_text("\n".join(lines[:j] + lines[j + 1:]) + "\n")
    with pytest.raises(IlrsFormatError, match="opens inside SOLUTION/EPOCHS"):
        read_sinex(p)


LINES = CRD.read_text().splitlines()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(k=st.integers(0, len(LINES) - 1), pos=st.integers(0, 90), ch=st.sampled_from(list("0123456789.-+ eExna\t")))
def test_any_one_character_change_reads_or_is_refused_with_its_line(tmp_path, k, pos, ch):
    lines = list(LINES)
    line = lines[k]
    pos = min(pos, len(line))
    lines[k] = line[:pos] + ch + line[pos + 1:]
    p = tmp_path / "fuzz.npt"
    p.write_text("\n".join(lines) + "\n")
    try:
        sessions = read_crd(p)
    except IlrsFormatError as exc:
        assert "fuzz.npt" in str(exc)
        return
    for s in sessions:
        for r in s.ranges:
            assert 0 < r.time_of_flight < 10 and math.isfinite(r.time_of_flight)


def test_a_calibration_record_before_the_session_start_keeps_the_day():
    """Potsdam's session of 17 January 2022 opens (h4) at 20:24:52 and holds a calibration record of
    18:52: the ranges stay on the 17th, inside the session's h4 span, not a day later."""
    from models.files import DATA_DIR
    sessions = read_crd(DATA_DIR / "slr" / "sentinel3a-2022" / "sentinel3a_202201.npt")
    for s in sessions:
        assert s.ranges, "a session without ranges"
        lo = min(r.epoch for r in s.ranges)
        hi = max(r.epoch for r in s.ranges)
        assert -3600.0 < (lo - s.start) and (hi - s.start) < 6 * 3600.0, (s.station_id, s.start.iso("UTC", 0))
    pot = [s for s in sessions if s.station_id == "7841" and s.start.iso("UTC", 0) == "2022-01-17T20:24:52"]
    assert len(pot) == 1 and pot[0].ranges[0].epoch.iso("UTC", 0)[:10] == "2022-01-17"
