"""Gravity field: loader errors, kernel vs reference vs extended precision, gradient vs differences."""
import math

import mpmath
import numpy as np
import pytest

from models.files import DATA_DIR
from models.gravity import GravityField, ICGEMError, acceleration_reference, kaula_extend, load_field
from models.icgem import norm_factor as _norm_factor

GGM = DATA_DIR / "gravity" / "GGM05S.gfc"

# exact poles, the equator and general points, at GRACE-like and GRM-like radii
POINTS = np.array([
    [0.0, 0.0, 6878137.0],
    [0.0, 0.0, -6538137.0],
    [6878137.0, 0.0, 0.0],
    [0.0, -6700000.0, 0.0],
    [3.0e6, -4.0e6, 5.0e6],
    [-2.1e6, 1.3e6, -6.4e6],
])


def cunningham_mpmath(r, gm, R, C, S, N, dps=40):
    """Cunningham V/W recursion (Montenbruck & Gill 3.2.4), unnormalised, in mpmath."""
    mpmath.mp.dps = dps
    x, y, z = (mpmath.mpf(float(v)) for v in r)
    R = mpmath.mpf(R)
    r2 = x * x + y * y + z * z
    rho = R * R / r2
    x0, y0, z0 = R * x / r2, R * y / r2, R * z / r2
    V = [[mpmath.mpf(0)] * (N + 3) for _ in range(N + 3)]
    W = [[mpmath.mpf(0)] * (N + 3) for _ in range(N + 3)]
    V[0][0] = R / mpmath.sqrt(r2)
    for m in range(N + 2):
        if m > 0:
            V[m][m] = (2 * m - 1) * (x0 * V[m - 1][m - 1] - y0 * W[m - 1][m - 1])
            W[m][m] = (2 * m - 1) * (x0 * W[m - 1][m - 1] + y0 * V[m - 1][m - 1])
        if m + 1 <= N + 1:
            V[m + 1][m] = (2 * m + 1) * z0 * V[m][m]
            W[m + 1][m] = (2 * m + 1) * z0 * W[m][m]
        for n in range(m + 2, N + 2):
            V[n][m] = ((2 * n - 1) * z0 * V[n - 1][m] - (n + m - 1) * rho * V[n - 2][m]) / (n - m)
            W[n][m] = ((2 * n - 1) * z0 * W[n - 1][m] - (n + m - 1) * rho * W[n - 2][m]) / (n - m)
    ax = ay = az = mpmath.mpf(0)
    for m in range(N + 1):
        for n in range(m, N + 1):
            nf = mpmath.sqrt((2 - (m == 0)) * (2 * n + 1) * mpmath.factorial(n - m) / mpmath.factorial(n + m))
            c = mpmath.mpf(float(C[n, m])) * nf
            s = mpmath.mpf(float(S[n, m])) * nf
            if m == 0:
                ax -= c * V[n + 1][1]
                ay -= c * W[n + 1][1]
                az -= (n + 1) * c * V[n + 1][0]
            else:
                fac = mpmath.factorial(n - m + 2) / mpmath.factorial(n - m)
                ax += 0.5 * ((-c * V[n + 1][m + 1] - s * W[n + 1][m + 1]) + fac * (c * V[n + 1][m - 1] + s * W[n + 1][m - 1]))
                ay += 0.5 * ((-c * W[n + 1][m + 1] + s * V[n + 1][m + 1]) + fac * (-c * W[n + 1][m - 1] + s * V[n + 1][m - 1]))
                az += (n - m + 1) * (-c * V[n + 1][m] - s * W[n + 1][m])
    f = mpmath.mpf(gm) / (R * R)
    return np.array([float(f * ax), float(f * ay), float(f * az)])


@pytest.fixture(scope="module")
def ggm180():
    return GravityField.from_icgem(GGM, 180)


def test_loader_header(ggm180):
    assert ggm180.gm == 3.986004415e14 and ggm180.radius == 6378136.3
    assert ggm180.tide_system == "zero_tide"
    assert abs(ggm180.C[2, 0] + 4.8416945732e-4) < 1e-15
    assert ggm180.synthetic_from is None


@pytest.mark.parametrize("idx", range(len(POINTS)))
def test_acceleration_extended_precision_degree180(ggm180, idx):
    """Relative error < 1e-12 at degree 180 against a 40-digit Cunningham evaluation."""
    r = POINTS[idx]
    exact = cunningham_mpmath(r, ggm180.gm, ggm180.radius, ggm180.C, ggm180.S, 180)
    a = ggm180.acceleration(r)
    assert np.linalg.norm(a - exact) / np.linalg.norm(exact) < 1e-12
    # perturbation part too: relative to the non-central acceleration magnitude
    central = -ggm180.gm * r / np.linalg.norm(r) ** 3
    assert np.linalg.norm(a - exact) / np.linalg.norm(exact - central) < 1e-9


def test_kernel_matches_reference(ggm180):
    for r in POINTS:
        ref = acceleration_reference(r, ggm180.gm, ggm180.radius, ggm180.C, ggm180.S, 180, 180)
        assert np.linalg.norm(ggm180.acceleration(r) - ref) < 1e-13 * np.linalg.norm(ref)
    # a truncated order
    f = GravityField.from_icgem(GGM, 60, 30)
    r = POINTS[4]
    ref = acceleration_reference(r, f.gm, f.radius, f.C, f.S, 60, 30)
    assert np.linalg.norm(f.acceleration(r) - ref) < 1e-13 * np.linalg.norm(ref)


@pytest.mark.parametrize("degree, order", [(2, 0), (2, 1), (2, 2), (3, 3), (7, 4), (12, 11), (25, 25), (40, 39)])
def test_kernels_match_the_reference_at_every_parity_of_order(degree, order):
    """The kernels run the columns two at a time, and a last one alone when their number is odd:
    the acceleration of both kernels against the readable reference at even and odd orders, the
    gradient's acceleration the same, the gradient against central differences."""
    f = GravityField.from_icgem(GGM, degree, order)
    for r in POINTS:
        ref = acceleration_reference(r, f.gm, f.radius, f.C, f.S, degree, order)
        a, H = f.acceleration_and_gradient(r)
        assert np.linalg.norm(f.acceleration(r) - ref) < 1e-13 * np.linalg.norm(ref)
        assert np.linalg.norm(a - ref) < 1e-13 * np.linalg.norm(ref)
        Hn = np.column_stack([(f.acceleration(r + d) - f.acceleration(r - d)) / 2.0 for d in np.eye(3)])
        assert np.abs(H - Hn).max() < 1e-6 * np.abs(H).max()


def test_vectorised_matches_pointwise(ggm180):
    a = ggm180.acceleration(POINTS)
    a2, h2 = ggm180.acceleration_and_gradient(POINTS)
    for k, r in enumerate(POINTS):
        assert np.array_equal(a[k], ggm180.acceleration(r))
        assert np.allclose(a2[k], a[k], rtol=0, atol=1e-15 * 10)
        assert h2.shape == (len(POINTS), 3, 3)


@pytest.mark.parametrize("idx", range(len(POINTS)))
def test_gradient_central_differences(ggm180, idx):
    r = POINTS[idx]
    _, H = ggm180.acceleration_and_gradient(r)
    Hn = np.zeros((3, 3))
    for k in range(3):
        d = np.zeros(3)
        d[k] = 1.0
        Hn[:, k] = (ggm180.acceleration(r + d) - ggm180.acceleration(r - d)) / 2.0
    assert np.abs(H - Hn).max() / np.abs(H).max() < 1e-6
    assert abs(np.trace(H)) < 1e-12 * np.abs(H).max()      # Laplace
    assert np.allclose(H, H.T, rtol=0, atol=1e-15 * np.abs(H).max())


def test_degree_2190_does_not_overflow():
    f = GravityField.from_icgem(GGM, 2190, synthetic=True, seed=3)
    assert "synthetic" in f.name and f.synthetic_from == 181
    pts = np.array([[0, 0, 6.55e6], [6.55e6, 0, 0], [3.3e6, 3.3e6, 4.6e6], [1.0, 1.0, -6.55e6]])
    a, H = f.acceleration_and_gradient(pts)
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(H))
    g = np.linalg.norm(a, axis=1)
    assert np.all(np.abs(g - f.gm / 6.55e6 ** 2) < 0.05 * g)


def test_degree_above_maximum_is_an_error():
    with pytest.raises(ValueError, match="synthetic=True"):
        GravityField.from_icgem(GGM, 200)


def test_kaula_extension_is_seeded_and_follows_the_rule():
    C = np.zeros((3, 3))
    C1, _ = kaula_extend(C, C, 400, seed=5)
    C2, _ = kaula_extend(C, C, 400, seed=5)
    assert np.array_equal(C1, C2)
    rms = np.sqrt(np.mean(C1[300, :301] ** 2))
    assert abs(rms / (1e-5 / 300 ** 2) - 1) < 0.2


def test_coefficient_partials_match_difference(ggm180):
    r = POINTS[4]
    coeffs = [("C", 2, 0), ("S", 16, 15), ("C", 33, 33)]
    P = ggm180.coefficient_partials(r, coeffs)
    for k, (kind, n, m) in enumerate(coeffs):
        val = (ggm180.C if kind == "C" else ggm180.S)[n, m]
        d = 1e-2          # the acceleration is linear in the coefficient: a large step is exact
        fp = ggm180.with_coefficients({(kind, n, m): val + d}).acceleration(r)
        fm = ggm180.with_coefficients({(kind, n, m): val - d}).acceleration(r)
        fd = (fp - fm) / (2 * d)
        assert np.allclose(P[:, k], fd, rtol=1e-9, atol=1e-12)


def test_unnormalised_file_and_reference_factor(tmp_path):
    p = tmp_path / "u.gfc"
    c20 = -4.84e-4 * _norm_factor(2, 0)
    p.write_text("product_type gravity_field\nearth_gravity_constant 3.986004415E+14\nradius 6378136.3\n"
                 "max_degree 2\nnorm unnormalized\nend_of_head\ngfc 0 0 1.0 0.0\n"
                 f"gfc 2 0 {c20:.15e} 0.0\n")
    f = GravityField.from_icgem(p, zero_fill=True)           # C21..S22 are not in the file
    assert math.isclose(f.C[2, 0], -4.84e-4, rel_tol=1e-13)


@pytest.mark.parametrize("body, message", [
    ("gfc 2 0 -4.8D-4\n", "expected 'gfc L M C S"),
    ("gfc 2 x -4.8E-4 0.0\n", "not a number"),
    ("gfc 2 3 -4.8E-4 0.0\n", "order 3 not in 0..degree 2"),
    ("gfc 5 0 1E-6 0.0\n", "above max_degree"),
    ("xyz 2 0 1E-6 0.0\n", "unknown line key"),
    ("gfc 2 0 nan 0.0\n", "non-finite"),
])
def test_malformed_icgem_names_file_and_line(tmp_path, body, message):
    p = tmp_path / "bad.gfc"
    p.write_text("earth_gravity_constant 3.986004415E+14\nradius 6378136.3\nmax_degree 2\nend_of_head\n"
                 "gfc 0 0 1.0 0.0\n" + body)
    with pytest.raises(ICGEMError, match=message) as exc:
        GravityField.from_icgem(p)
    assert "bad.gfc:6" in str(exc.value)


def test_missing_header_key(tmp_path):
    p = tmp_path / "nohead.gfc"
    p.write_text("radius 6378136.3\nmax_degree 2\nend_of_head\n")
    with pytest.raises(ICGEMError, match="earth_gravity_constant"):
        GravityField.from_icgem(p)


def test_with_constants(ggm180):
    r = POINTS[4]
    same = ggm180.with_constants(3.9860044e14, 6378137.0, rescale=True)
    assert np.allclose(same.acceleration(r), ggm180.acceleration(r), rtol=1e-13)
    grm = ggm180.with_constants(3.986004404e14, 6378137.0)
    assert grm.gm == 3.986004404e14 and np.array_equal(grm.C, ggm180.C)


def test_time_variable_icgem_lines(tmp_path):
    p = tmp_path / "tv.gfc"
    p.write_text("product_type gravity_field\nmodelname TV\nearth_gravity_constant 3.986004415E+14\n"
                 "radius 6378136.3\nmax_degree 2\ntide_system tide_free\nend_of_head\n"
                 "gfc 0 0 1.0 0.0\n"
                 "gfct 2 0 -4.8416E-04 0.0 0 0 20050101\n"
                 "trnd 2 0 1.0E-11 0.0 0 0 20050101\n")
    static = GravityField.from_icgem(p, zero_fill=True)
    assert static.C[2, 0] == -4.8416e-4 and static.tide_system == "tide_free"
    later = GravityField.from_icgem(p, epoch_year=2015.0, zero_fill=True)
    assert abs(later.C[2, 0] - (-4.8416e-4 + 10 * 1e-11)) < 1e-18


def test_gradient_degree_keeps_the_orbit_and_truncates_the_partials():
    """EarthGravity(gradient_degree=30): the acceleration of the whole field, the gradient of the field
    truncated to degree 30 (to rounding), on the Python and the compiled paths alike."""
    from models.forces import EarthGravity, ForceModel
    from models.frames import IAU2006Rotation
    from models.propagation.kernel import CompiledForces
    from models.time import Epoch
    field = load_field("GGM05S", 120)
    rot = IAU2006Rotation(Epoch("2010-07-27T00:00:00"), eop=None)
    r, v = np.array([6.0e6, 2.5e6, 2.2e6]), np.array([-2000.0, 2500.0, 6000.0])
    full = ForceModel([EarthGravity(field)], rot)
    cut = ForceModel([EarthGravity(field, gradient_degree=30)], rot)
    low = ForceModel([EarthGravity(field.truncated(30))], rot)
    a_full, A_full = full.partials(100.0, r, v)[:2]
    a_low, A_low = low.partials(100.0, r, v)[:2]
    for a, A in (cut.partials(100.0, r, v)[:2], CompiledForces(cut, 0.0, 200.0).partials(100.0, r, v)[:2]):
        assert np.abs(a - a_full).max() < 1e-12 * np.linalg.norm(a_full)
        assert np.abs(A - A_low).max() < 1e-12 * np.abs(A_low).max()
        assert np.abs(A - A_full).max() > 1e-7 * np.abs(A_full).max()         # the truncation is real
    with pytest.raises(ValueError, match="gradient_degree"):
        EarthGravity(field, gradient_degree=1)
