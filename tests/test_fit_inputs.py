"""od fit on unusual or wrong laser-ranging files and jobs: each is refused with one line naming the
file and line (or the key), exit status 2, nothing written; the ones a user may rightly give (a
file cut before its trailer) are fitted with a warning."""
import pytest

from conftest import edited_job
from models.files import DATA_DIR
from od.apps.fit import DEFAULT_FIT
from od.cli import main

D = DATA_DIR / "slr" / "lageos2-2016"
FILES = {"crd": D / "lageos2_20160214.npt", "cpf": D / "lageos2_cpf_160213_5441.sgf",
         "snx": D / "SLRF2014_POS+VEL_2030.0_200428.snx", "ecc": D / "ecc_une.snx"}


def _job(tmp_path, edit_job=None, **files):
    """The LAGEOS-2 job with some of its files replaced by edited copies (name -> text)."""
    text = DEFAULT_FIT.read_text().replace("data/slr/", str(DATA_DIR / "slr") + "/")
    for name, content in files.items():
        p = tmp_path / FILES[name].name
        p.write_text(content)
        text = text.replace(str(FILES[name]), str(p))
    return edited_job(tmp_path / "job.toml", text, edit_job)


def _lines(name):
    return FILES[name].read_text().splitlines(True)


def _crd_swap_first_two():
    ls = _lines("crd")
    k = [i for i, ln in enumerate(ls) if ln.startswith("11 ")][:2]
    ls[k[0]], ls[k[1]] = ls[k[1]], ls[k[0]]
    return "".join(ls)


def _crd_repeat_first():
    ls = _lines("crd")
    k = next(i for i, ln in enumerate(ls) if ln.startswith("11 "))
    return "".join(ls[:k + 1] + [ls[k]] + ls[k + 1:])


def _crd_pass_twice():
    """The file's first pass written again at its end (two files concatenated)."""
    ls = _lines("crd")
    start = next(i for i, ln in enumerate(ls) if ln.startswith("h2"))
    end = next(i for i, ln in enumerate(ls) if ln.startswith("h8"))
    h9 = next(i for i, ln in enumerate(ls) if ln.startswith("h9"))
    return "".join(ls[:h9] + ls[start:end + 1] + ls[h9:])


def _h4_field(k, value):
    def edit(ln):
        if not ln.startswith("h4"):
            return ln
        f = ln.split()
        f[k] = value
        return " ".join(f) + "\n"
    return "".join(edit(ln) for ln in _lines("crd"))


def _cpf_gap():
    ls = _lines("cpf")
    body = [i for i, ln in enumerate(ls) if ln.startswith("10 ")]
    return "".join(ln for i, ln in enumerate(ls) if not body[20] <= i < body[40])


def _cpf_days_later(days):
    def edit(ln):
        if not ln.startswith("10 "):
            return ln
        f = ln.split()
        f[2] = str(int(f[2]) + days)
        return " ".join(f) + "\n"
    return "".join(edit(ln) for ln in _lines("cpf"))


def _cpf_km():
    def edit(ln):
        if not ln.startswith("10 "):
            return ln
        f = ln.split()
        return " ".join(f[:5] + [f"{float(x) / 1000:.6f}" for x in f[5:8]]) + "\n"
    return "".join(edit(ln) for ln in _lines("cpf"))


def _sinex_estimate_twice():
    ls = _lines("snx")
    k = next(i for i, ln in enumerate(ls) if "STAX   7090" in ln)
    return "".join(ls[:k + 1] + [ls[k]] + ls[k + 1:])


def _sinex_velocities_times(f):
    def edit(ln):
        if ln[7:10] == "VEL" and " m/y " in ln:
            return ln[:47] + f"{float(ln[47:68]) * f:21.15E}" + ln[68:]
        return ln
    return "".join(edit(ln) for ln in _lines("snx"))


def _ecc_without(code):
    return "".join(ln for ln in _lines("ecc") if not (ln.startswith(f" {code} ") and "UNE" in ln))


REFUSED = [
    ("crd out of time order", {"crd": _crd_swap_first_two}, None,
     "lageos2_20160214.npt:14: range at 2016-02-13T13:43:02.400563 is before the range of line 12"),
    ("crd normal point twice", {"crd": _crd_repeat_first}, None, "lageos2_20160214.npt:13: range at"),
    ("crd pass twice", {"crd": _crd_pass_twice}, None, "repeats the range of line 12"),
    ("crd one-way ranges", {"crd": lambda: _h4_field(20, "1")}, None, "h4 range type 1 (one-way ranges)"),
    ("crd receive times only", {"crd": lambda: _h4_field(20, "3")}, None, "h4 range type 3 (receive times only)"),
    ("crd other target", {"crd": lambda: FILES["crd"].read_text().replace(
        "lageos2     9207002 5986    22195", "lageos1     7603901 1328     8820")}, None,
     "target (h3) is 'lageos1', ILRS id 7603901, but the job's satellite is 'lageos2'"),
    ("cpf with a gap", {"cpf": _cpf_gap}, None, "a gap of 6300 s after the record of line 23"),
    ("cpf in km", {"cpf": _cpf_km}, None, "lageos2_cpf_160213_5441.sgf:4: position"),
    ("cpf two years away", {"cpf": lambda: _cpf_days_later(730)}, None, "732.0 days from the fit epoch"),
    ("sinex estimate twice", {"snx": _sinex_estimate_twice}, None, "STAX of station 7090 solution 1 repeats"),
    ("sinex velocities in mm/y", {"snx": lambda: _sinex_velocities_times(1000.0)}, None, "is not a station's motion"),
    ("eccentricity missing", {"ecc": lambda: _ecc_without("7090")}, None, "station 7090: no eccentricity in ecc_une.snx"),
    ("fit epoch a month early", {}, {'epoch = "2016-02-11T13:00:00"': 'epoch = "2016-01-11T13:00:00"'},
     "'fit.epoch' 2016-01-11T13:00:00 is 31.0 days before the first range"),
    ("mass in grams", {}, {"mass = 405.38": "mass = 405380.0"}, "is the mass in grams"),
    ("state velocity in km/s", {}, {'cpf = "': 'state = [7049498.0, 5346456.0, 8307028.0, 1.0, 2.0, 3.0]\n'
                                              'state_epoch = "2016-02-11T13:00:00"\n# cpf = "'},
     "'apriori.state': the orbit's perigee"),
]


@pytest.mark.parametrize("name, files, edit, message", REFUSED, ids=[r[0] for r in REFUSED])
def test_wrong_tracking_files_and_jobs_are_refused_with_file_and_line(tmp_path, capsys, name, files, edit, message):
    p = _job(tmp_path, edit, **{k: f() for k, f in files.items()})
    status = main(["fit", str(p), "-q", "-o", str(tmp_path / "runs")])
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert message in err, err
    assert not (tmp_path / "runs").exists()


def test_a_crd_file_without_its_trailer_is_fitted_with_a_warning(tmp_path, capsys):
    text = "".join(ln for ln in _lines("crd") if ln[:2].lower() not in ("h8", "h9"))
    p = _job(tmp_path, crd=text)
    assert main(["fit", str(p), "-q", "-o", str(tmp_path / "runs")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "od fit: warning:" in err[0] and "ends without its h8 and h9 records" in err[0], err


def test_a_job_with_a_byte_order_mark_is_read(tmp_path):
    from od.apps.fit.job import load_fit_job
    p = _job(tmp_path)
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    assert load_fit_job(p).name == "lageos2-2016"


def test_a_wrong_eccentricity_is_not_called_converged_and_the_station_is_named(tmp_path, capsys):
    """A 100 m eccentricity is a legal SINEX value (some are kilometres): the fit cannot refuse it on
    reading, but its residuals, far above their sigmas, make it not converged, and the message
    names the station whose ranges fit worst."""
    def edit(ln):
        return ln[:46] + "100.0000" + ln[54:] if ln.startswith(" 7090 ") and "UNE" in ln else ln
    p = _job(tmp_path, ecc="".join(edit(ln) for ln in _lines("ecc")))
    assert main(["fit", str(p), "-q", "-o", str(tmp_path / "runs")]) == 1
    err = capsys.readouterr().err
    assert "times their sigmas" in err and "the largest residuals are station 7090's" in err, err


def test_the_ekf_judges_its_residuals_too(tmp_path, capsys):
    """The EKF+RTS on a wrong eccentricity (100 m): not converged, exit status 1, with the reason (the
    filter's own health, its NIS, fails first here; settled passes far above their sigmas would be
    judged by their residuals, as the batch is)."""
    def edit(ln):
        return ln[:46] + "100.0000" + ln[54:] if ln.startswith(" 7090 ") and "UNE" in ln else ln
    p = _job(tmp_path, {'estimator = "batch"': 'estimator = "ekf"'}, ecc="".join(edit(ln) for ln in _lines("ecc")))
    status = main(["fit", str(p), "-q", "-o", str(tmp_path / "runs")])
    err = capsys.readouterr().err
    assert status == 1, err
    assert "not converged" in err or "times their sigmas" in err, err


def test_a_fit_arc_the_cpf_does_not_cover_is_fitted_without_the_comparison(tmp_path, capsys):
    """The first pass alone (11 February; the CPF is of the 13th): no CPF comparison, no crash (an
    empty time array once failed in the trajectory's dense output)."""
    import json
    p = _job(tmp_path, {'# fit_until = "2016-02-14T03:00:00"': 'fit_until = "2016-02-11T16:00:00"'})
    assert main(["fit", str(p), "-q", "-o", str(tmp_path / "runs")]) == 0, capsys.readouterr().err
    out = json.loads((tmp_path / "runs" / "lageos2-2016" / "solution.json").read_text())
    assert "cpf" not in out and out["ranges_fitted"] == 6


def test_a_trajectory_sampled_at_no_time_is_empty():
    import numpy as np
    from models.propagation import Propagator
    from conftest import grace_like_model
    model = grace_like_model(degree=4, burns=False, empirical=False, estimate=False)
    x0 = np.array([6.878e6, 0.0, 0.0, 0.0, 7.6e3, 0.0])
    traj = Propagator(model).propagate(x0, 600.0)
    assert traj.state(np.array([])).shape == (0, 6)


def test_an_unobservable_parameter_is_refused_naming_the_keys_to_change(tmp_path, capsys, monkeypatch):
    """Where only the data can tell (the normal matrix singular in Cr and a burn), the one line says
    which job keys to change."""
    from od.estimation import BatchLeastSquares
    from od.estimation.normal import Unobservable

    def singular(self):
        raise Unobservable(["srp.Cr", "burn1.dv1"], "zero diagonal")
    monkeypatch.setattr(BatchLeastSquares, "solve", singular)
    p = _job(tmp_path)
    assert main(["fit", str(p), "-q", "-o", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "srp.Cr" in err[0] and "satellite.estimate_cr = false" in err[0] and "dv_sigma_m_s for [[burns]] burn1" \
        in err[0], err
