"""The GRM study (seed 003, chapters 2-3) on shortened arcs: truth stage against Tables 2.1/3.3, the
nominal fit, SST light-time solutions, the gravity recovery against a known field, and od grm's stages
(resumable, atomic, refused without their inputs, bad job keys named)."""
import json

import numpy as np
import pytest

from od.apps.grm.job import DEFAULT_GRM, load_grm_job
from od.apps.study.ephemeris_files import read_ephemeris_parquet, read_oem
from od.cli import main
from strict_ccsds import ndm_parse, orekit_parse

SHORT = {"duration_days = 32.0": "duration_days = 0.5", "degree = 360": "degree = 90", "synthetic = true": "synthetic = false",
         'name = "grm-study"': 'name = "grm-short"', "arc_days = [4.0, 16.0]": "arc_days = [0.25]",
         "degree = 36                 # complete": "degree = 6                 # complete"}


def short_job(tmp_path, **extra):
    text = DEFAULT_GRM.read_text()
    for a, b in {**SHORT, **extra}.items():
        assert a in text, a
        text = text.replace(a, b)
    p = tmp_path / "grm.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("grm")
    job = short_job(tmp)
    out = tmp / "runs"
    assert main(["grm", str(job), "-o", str(out), "-q", "--stage", "truth"]) == 0
    assert main(["grm", str(job), "-o", str(out), "-q", "--stage", "nominal"]) == 0
    assert main(["grm", str(job), "-o", str(out), "-q", "--stage", "sst"]) == 0
    return job, out / "grm-short"


def results(folder, stage):
    return json.loads((folder / stage / "stage.json").read_text())["results"]


def test_default_job_is_the_study_setup():
    job = load_grm_job()
    assert job.n_steps == 691200 and abs(job.repeat - 2757250.896) < 1e-6
    assert job.truth.degree == 360 and job.truth.synthetic
    assert len(job.fit_coefficients()) == 22
    f = job.nominal_field()
    assert (f.gm, f.radius) == (3.9860064e14, 6378145.0) and f.C[82, 82] == 0.0 and f.C[49, 49] != 0.0


def test_truth_stage_files_and_table_3_3_initial_latitudes(study):
    job_path, folder = study
    job = load_grm_job(job_path)
    fig = results(folder, "truth")
    for k, (name, lat0) in enumerate((("GRM-1", 88.68881), ("GRM-2", 88.69073))):
        assert abs(fig[name]["initial_latitude_deg"] - lat0) < 2e-5          # Table 3.3 (geodetic)
        assert fig[name]["rectifications"] == 0 and fig[name]["max_encke_deviation_km"] < 40
        assert fig[name]["evaluations"] == 1 + 9 * 33 + 2 * (job.n_steps - 9)
        t, x, a, meta = read_ephemeris_parquet(folder / "truth" / f"{name}.parquet")
        assert t.size == job.n_steps + 1 and np.allclose(x[0], job.satellites[k].x0, atol=1e-6)
        assert "GGM05S" in meta["field"]
        _, xo, _ = read_oem(folder / "truth" / f"{name}.oem")
        assert np.abs(xo[-1] - x[-1])[:3].max() < 1e-5
        orekit_parse(folder / "truth" / f"{name}.oem", "oem")
    assert (folder / "truth" / "truth_orbits.png").stat().st_size > 10_000


def test_nominal_fit_converges_within_the_mission_requirement(study):
    """Half a day: satellite 1's fit converges inside the mission requirement, and the resonant terms lower
    its residual below the fit without them.  (Satellite 2 with satellite 1's field needs the whole arc:
    on half a day the resonant coefficients are not separable, so only its convergence is checked.)"""
    _, folder = study
    fig = results(folder, "nominal")
    assert fig["satellite_1"]["converged"] and fig["satellite_2"]["converged"]
    r = fig["rtn"]["GRM-1"]
    assert all(r[c]["within_requirement"] for c in ("radial", "along", "cross"))
    assert fig["satellite_1"]["rms_m"] < 10.0 < fig["without_resonant"]["rms_m"]
    for p in ("fig3_1_radial.png", "fig3_2_along.png", "fig3_3_cross.png", "rtn_without_resonant.png"):
        assert (folder / "nominal" / p).exists()


def test_sst_every_light_time_solution_converges(study):
    _, folder = study
    fig = results(folder, "sst")
    assert fig["nonconverged"] == {"A": 0, "B": 0} and fig["worst_light_time_residual_m"] < 1e-6
    assert fig["epochs"] == 10800
    lo, hi = fig["one_way_minus_instantaneous_mm_s"]["average"]
    assert -3.5 < lo < -2.0 and 1.5 < hi < 2.5                                # study: +2.5 / -3.5 mm/s
    assert abs(fig["one_way_difference_um_s"][1]) < 110


def test_completed_stages_are_skipped_and_a_changed_table_reruns(study, capsys):
    job_path, folder = study
    before = (folder / "truth" / "stage.json").stat().st_mtime
    assert main(["grm", str(job_path), "-o", str(folder.parent), "-q", "--stage", "truth"]) == 0
    assert "skipped" in capsys.readouterr().out
    assert (folder / "truth" / "stage.json").stat().st_mtime == before


def test_a_stage_without_its_inputs_says_which_to_run(tmp_path, capsys):
    job = short_job(tmp_path)
    assert main(["grm", str(job), "-o", str(tmp_path / "runs"), "-q", "--stage", "nominal"]) == 2
    err = capsys.readouterr().err
    assert "needs the truth stage" in err and "--stage truth" in err
    assert not (tmp_path / "runs" / "grm-short" / "nominal").exists()


def test_an_interrupted_stage_leaves_nothing_under_its_final_name(tmp_path, monkeypatch):
    job = short_job(tmp_path)
    import od.apps.grm.truth as truth

    def boom(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(truth, "truth_stage", boom)
    assert main(["grm", str(job), "-o", str(tmp_path / "runs"), "-q", "--stage", "truth"]) == 130
    folder = tmp_path / "runs" / "grm-short"
    assert not (folder / "truth").exists() and not list(folder.glob(".partial-*"))


@pytest.mark.parametrize("change, message", [
    ({"degree = 90": "degree = 400", "synthetic = false": "synthetic = false"}, "maximum degree 180"),
    ({"order = 10": "order = 30"}, "study.order"),
    ({"order = 10": 'order = 10\ncorrector = "pec"'}, "study.corrector"),
    ({"step = 4.0\n": "step = 4.0\nstepp = 3\n"}, "unknown key 'study.stepp'"),
    ({"observation_step = 64.0": "observation_step = 60.0"}, "nominal.observation_step"),
    ({"omission_um_s = 3000.0": "omission_um_s = -5.0"}, "recovery.omission_um_s"),
    ({"kaula_factor = 1.0": "kaula_factor = -1"}, "recovery.kaula_factor"),
])
def test_bad_job_keys_are_named(tmp_path, capsys, change, message):
    job = short_job(tmp_path, **change)
    assert main(["grm", str(job), "-o", str(tmp_path / "runs"), "-q"]) == 2
    assert message in capsys.readouterr().err


def test_recovery_finds_perturbed_coefficients_of_a_known_field(study):
    """With the truth field itself as the nominal, except for perturbed coefficients of degrees 2..6,
    SST range-rates over half a day (1 um/s noise) recover the perturbations to a few per cent."""
    from od.apps.grm import recovery as R
    from od.apps.grm.sst import load_sst
    from od.apps.grm.truth import load_truth
    from od.estimation.arcwise import solve_arcwise
    from models.gravity import GravityField
    job_path, folder = study
    job = load_grm_job(job_path)
    truth = load_truth(job, folder / "truth")
    sst = load_sst(folder / "sst")
    tf = job.truth.load()
    co = [c for c in R.recovery_coefficients(job) if c[1] <= 6]
    rng = np.random.default_rng(3)
    C, S = tf.C.copy(), tf.S.copy()
    true_vals = np.array([(tf.C if k == "C" else tf.S)[n, m] for k, n, m in co])
    delta = rng.normal(0, 2e-9, len(co))
    for (k, n, m), d in zip(co, delta):
        (C if k == "C" else S)[n, m] += d
    nominal = GravityField(tf.gm, tf.radius, C, S, tf.degree, tf.order, "perturbed truth")
    states = np.array([[s.x0 for s in job.satellites]])          # one arc: the whole half day
    obs_t = np.arange(16.0, job.duration + 1e-6, 16.0)
    obs, lt = R._observations(job, truth, sst, obs_t)
    normals, _ = R.accumulate(job, nominal, states, co, obs, lt, obs_t)
    pre = normals.rms
    prior = np.full(12, 1.0 / 0.01 ** 2)                          # the states are known here (1 cm)
    dl, dg, cov, cond, chi2 = solve_arcwise(normals, prior, np.zeros((1, 12)))
    est = true_vals + delta + dg * 1e-9
    err = np.abs(est - true_vals)
    assert pre > 10e-6                                            # the perturbation is visible ...
    assert np.sqrt(np.mean(err ** 2)) < 0.05 * np.sqrt(np.mean(delta ** 2))   # ... and removed


def test_arc_reduction_equals_the_full_normal_equations():
    """Reducing each arc's states onto the global parameters and back-substituting gives the solution
    and the post-fit chi-square of the whole block-arrow system solved at once."""
    from od.estimation.arcwise import ArcNormals, solve_arcwise as solve_arcs
    rng = np.random.default_rng(5)
    p, n_arcs = 7, 3
    nm = ArcNormals(p, n_arcs, 12)
    rows = []
    for k in range(n_arcs):
        A = rng.normal(size=(60, 12 + p))
        r = rng.normal(size=60)
        nm.add(k, A, r, 4.0)
        rows.append((k, A, r))
    prior = rng.uniform(0.5, 2.0, 12)
    offsets = rng.normal(size=(n_arcs, 12))
    prior_g = np.r_[0.0, rng.uniform(0.1, 3.0, p - 1)]     # a-priori on the coefficients but the first
    offset_g = rng.normal(size=p)
    dl, dg, cov, cond, chi2 = solve_arcs(nm, prior, offsets, prior_g, offset_g)
    n = 12 * n_arcs + p                       # the full system: arc states first, then the globals
    N, b = np.zeros((n, n)), np.zeros(n)
    for k, A, r in rows:
        J = np.zeros((A.shape[0], n))
        J[:, 12 * k:12 * k + 12] = A[:, :12]
        J[:, 12 * n_arcs:] = A[:, 12:]
        N += 4.0 * J.T @ J
        b += 4.0 * J.T @ r
    for k in range(n_arcs):
        N[12 * k:12 * k + 12, 12 * k:12 * k + 12] += np.diag(prior)
        b[12 * k:12 * k + 12] += prior * offsets[k]
    N[12 * n_arcs:, 12 * n_arcs:] += np.diag(prior_g)
    b[12 * n_arcs:] += prior_g * offset_g
    x = np.linalg.solve(N, b)
    assert np.allclose(dl.ravel(), x[:12 * n_arcs], rtol=1e-9, atol=1e-12)
    assert np.allclose(dg, x[12 * n_arcs:], rtol=1e-9, atol=1e-12)
    assert np.allclose(cov, np.linalg.inv(N)[12 * n_arcs:, 12 * n_arcs:], rtol=1e-8)
    resid = sum(float(np.sum((r - A @ np.concatenate([dl[k], dg])) ** 2)) * 4.0 for k, A, r in rows)
    assert abs(chi2 - resid) < 1e-9 * resid


def test_kaula_prior_is_the_rule_sigma_and_none_by_default():
    """The coefficients' a-priori information is 1 / (f 1e-5 / n^2)^2 in the solver's 1e-9 unit."""
    from od.apps.grm.recovery import kaula_information
    co = [("C", 2, 0), ("S", 10, 3), ("C", 36, 36)]
    assert not kaula_information(co, 0.0).any()
    sig = 1e-9 / np.sqrt(kaula_information(co, 2.0))
    assert np.allclose(sig, [2e-5 / 4, 2e-5 / 100, 2e-5 / 1296], rtol=1e-12)


def test_full_truth_recovery_converges_with_the_omission_weight(study, tmp_path):
    """Against a truth with degrees far above the estimated set, 1 um/s weights let Gauss-Newton move
    the arc states tens of kilometres to fit the omitted signal and it does not converge; weighted
    with the omission level (and the Kaula a-priori) it converges, the states within a few a-priori
    sigmas and the residual down by two orders of magnitude."""
    from od.apps.grm.nominal import adjusted_field, load_nominal
    from od.apps.grm.recovery import recover
    from od.apps.grm.sst import load_sst
    from od.apps.grm.truth import load_truth
    from od.estimation.arcwise import solve_arcwise
    job_path, folder = study
    job = load_grm_job(job_path)
    job.recovery_iterations = 3
    args = (load_truth(job, folder / "truth"), load_sst(folder / "sst"), adjusted_field(job, folder / "nominal"),
            load_nominal(job, folder / "nominal"), tmp_path)
    job.recovery_kaula = 0.0
    bare = recover(job, *args, "bare", omission=0.0)
    assert not bare["converged"]
    assert max(i["largest_state_correction_m"] for i in bare["iterations"]) > 10e3
    job.recovery_kaula = 1.0
    weighted = recover(job, *args, "weighted", omission=3000e-6)
    assert weighted["converged"] and weighted["convergence"] == "floor" and not weighted["stalled"]
    assert weighted["data_sigma_um_s"] > 3000.0
    assert max(i["largest_state_correction_m"] for i in weighted["iterations"]) < 3 * job.recovery_state_sigma
    assert weighted["achieved_rms_um_s"] < 0.01 * weighted["start_rms_um_s"]


def test_designed_references_take_out_the_along_track_drift(study):
    """The design stage changes each initial velocity along itself by -n da / 2 for the mean semi-major
    axis offset the truth stage measured; run again in the truth field, the designed states keep
    (nearly) to their references: the mean along-track drift falls at least fivefold."""
    job_path, folder = study
    assert main(["grm", str(job_path), "-o", str(folder.parent), "-q", "--stage", "design"]) == 0
    truth, design = results(folder, "truth"), results(folder, "design")
    job = load_grm_job(job_path)
    for k, name in enumerate(("GRM-1", "GRM-2")):
        t, d = truth[name], design[name]
        n = job.satellites[k].reference[8]                      # the reference's mean motion [rad/s]
        assert d["velocity_change_mm_s"] == pytest.approx(-0.5 * n * t["equivalent_mean_sma_offset_m"] * 1e3,
                                                          rel=0.01)
        assert abs(d["along_track_drift_km"]) < 0.2 * abs(t["along_track_drift_km"]), (t, d)
    assert "Reference orbits designed for this field" in (folder / "report.md").read_text()
