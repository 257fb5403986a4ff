"""Spherical-harmonic gravity fields: ICGEM loader, acceleration, gradient, coefficient partials.

Formulation
-----------
Pines' singularity-free form (GRM study eq. 2.5) with direction cosines
s, t, u = x/r, y/r, z/r.  With fully normalised coefficients Cbar, Sbar and
normalised derived Legendre functions Abar_nm(u) = Pbar_nm / cos^m(phi),

    g = (a1, a2, a3) + a4 (s, t, u),
    a1 = 1/r sum rho_n m Abar_nm (C r_{m-1} + S i_{m-1})
    a2 = 1/r sum rho_n m Abar_nm (S r_{m-1} - C i_{m-1})
    a3 = 1/r sum rho_n q1 Abar_{n,m+1} (C r_m + S i_m)
    a4 = -1/r sum rho_n q2 Abar_{n+1,m+1} (C r_m + S i_m)

where rho_n = mu/r (R/r)^n, r_m + j i_m = (s + j t)^m and q1, q2 are ratios
of normalisation factors.  The gradient (Hessian of the potential) is
H = [a_ij] + b e^T + e b^T + a44 e e^T + (a4/r) I from the same functions,
with higher shifts of the Legendre index.

The fast kernels run the recursion column by column (fixed j) on the product
rho_n * Abar_{n,j} * cos^{j-1}(phi) (cos^{j-2} for the gradient), so nothing
overflows at high degree (the plain derived Legendre functions reach 1e450 near
the poles at degree 2190) and the poles are regular.  Sectorial seeds carry a
scale of 1e280 that keeps them from underflowing at high order.

:func:`acceleration_reference` is a slow, readable evaluation of the equations
above in numpy (plain Abar_nm and (s+jt)^m); the compiled kernels are tested
against it and against an extended-precision Cunningham evaluation.

>>> f = GravityField.from_icgem(DATA_DIR / "gravity" / "GGM05S.gfc", degree=20)
>>> a = f.acceleration([6878137.0, 0.0, 0.0])
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.compiled import kernel_jit

from .files import DATA_DIR

SCALE = 1e280

# ============================================================================ ICGEM loader


class ICGEMError(ValueError):
    """A malformed ICGEM file: the message names file, line and problem."""


@dataclass
class _Raw:
    header: dict
    C: np.ndarray
    S: np.ndarray
    nmax: int


MAX_DEGREE = 10800          #: the highest degree a field file may declare (memory grows as degree squared)
_COEFF_KEYS = ("gfc", "gfct")
_TIME_KEYS = ("trnd", "dot", "asin", "acos")


def _exponent_digits(token):
    """Digits of a number's exponent (None without one): a truncated '1.23E-0' has fewer than '1.23E-06'."""
    for mark in ("E", "e"):
        if mark in token:
            exp = token.split(mark, 1)[1].lstrip("+-")
            return len(exp)
    return None


def _header_number(header, key, where):
    try:
        value = float(header[key].replace("D", "E").replace("d", "e"))
    except ValueError:
        raise ICGEMError(f"{where}: header value of '{key}' is not a number: {header[key]!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ICGEMError(f"{where}: header value of '{key}' must be positive and finite, got {header[key]!r}")
    return value


def _parse_icgem(path: Path, epoch_year: float | None, zero_fill: bool = False) -> _Raw:
    """Read an ICGEM file; every malformed line is an ICGEMError naming the file and the line.

    Refused: a header without GM, radius or max_degree (or with non-finite or non-positive values, or a
    max_degree above :data:`MAX_DEGREE`); unknown line keys; non-numeric or non-finite fields; a line
    with fewer fields than the first coefficient line, or a number cut short (an exponent with fewer
    digits than the file's); a duplicated (n, m); an order above the degree or a degree above the
    header's; and coefficients missing below the highest degree present, unless ``zero_fill``."""
    header: dict[str, str] = {}
    in_head = True
    nmax = None
    coeffs = {}                     # (n, m) -> (C, S, line number)
    timevar = []
    width = None                    # fields of the first coefficient line
    exp_digits = None
    with open(path, "rb") as fb:
        raw_bytes = fb.read()
    if b"\x00" in raw_bytes:
        raise ICGEMError(f"{path}: binary data (NUL bytes): not an ICGEM text file")
    try:
        text_all = raw_bytes.decode("utf-8")
    except UnicodeDecodeError:
        text_all = raw_bytes.decode("latin-1")
    for lineno, line in enumerate(text_all.splitlines(), 1):
        text = line.strip()
        if not text:
            continue
        where = f"{path}:{lineno}"
        if in_head:
            if text.startswith("end_of_head"):
                in_head = False
                for key in ("earth_gravity_constant", "radius", "max_degree"):
                    if key not in header:
                        raise ICGEMError(f"{where}: header ends without '{key}'")
                _header_number(header, "earth_gravity_constant", where)
                _header_number(header, "radius", where)
                try:
                    nmax = int(header["max_degree"])
                except ValueError:
                    raise ICGEMError(f"{where}: header max_degree is not an integer: {header['max_degree']!r}") from None
                if not 0 <= nmax <= MAX_DEGREE:
                    raise ICGEMError(f"{where}: header max_degree {nmax} outside 0..{MAX_DEGREE}")
                continue
            parts = text.split()
            if len(parts) >= 2:
                header[parts[0].lower()] = parts[1]
            continue
        parts = text.split()
        key = parts[0].lower()
        # Fortran double-precision exponents (1.0D-06) in the numeric fields only
        parts = parts[:1] + [p.replace("D", "E").replace("d", "e") for p in parts[1:]]
        if key not in _COEFF_KEYS + _TIME_KEYS:
            raise ICGEMError(f"{where}: unknown line key {parts[0]!r}: {text[:80]!r}")
        if len(parts) < 5:
            raise ICGEMError(f"{where}: expected '{key} L M C S ...', got {text[:80]!r}")
        try:
            n, m = int(parts[1]), int(parts[2])
            c, s_ = float(parts[3]), float(parts[4])
            if key == "gfc":
                for extra in parts[5:]:             # the sigmas
                    float(extra)
        except ValueError:
            raise ICGEMError(f"{where}: a field is not a number: {text[:80]!r}") from None
        if not (0 <= m <= n):
            raise ICGEMError(f"{where}: order {m} not in 0..degree {n}: {text[:80]!r}")
        if n > nmax:
            raise ICGEMError(f"{where}: degree {n} above max_degree {nmax} of the header")
        if not (math.isfinite(c) and math.isfinite(s_)):
            raise ICGEMError(f"{where}: non-finite coefficient: {text[:80]!r}")
        if n >= 1 and max(abs(c), abs(s_)) > 1.0 and header.get("norm", "fully_normalized").lower() == "fully_normalized":
            raise ICGEMError(f"{where}: |coefficient| > 1 cannot be a fully normalised Stokes coefficient: {text[:80]!r}")
        if n == 0 and key in _COEFF_KEYS and abs(c - 1.0) > 1e-9:
            raise ICGEMError(f"{where}: C(0, 0) must be 1 (the central term is GM itself), got {parts[3]}")
        if key in _COEFF_KEYS:
            if width is None:
                width = len(parts)
                exp_digits = _exponent_digits(parts[3])
            elif len(parts) < width:
                raise ICGEMError(f"{where}: {len(parts)} fields where the file's coefficient lines have {width} "
                                 f"(truncated line?): {text[:80]!r}")
            if exp_digits is not None and any(_exponent_digits(tok) != exp_digits for tok in parts[3:5]):
                raise ICGEMError(f"{where}: a number is cut short (the file writes exponents of {exp_digits} "
                                 f"digits): {text[:80]!r}")
            if m == 0 and s_ != 0.0:
                raise ICGEMError(f"{where}: S({n}, 0) must be zero (columns swapped?): {text[:80]!r}")
            if (n, m) in coeffs:
                raise ICGEMError(f"{where}: coefficient ({n}, {m}) given twice (first on line {coeffs[(n, m)][2]})")
            coeffs[(n, m)] = (c, s_, lineno)
        else:
            timevar.append((key, n, m, c, s_, parts))
    if in_head:
        raise ICGEMError(f"{path}: no 'end_of_head' line: not an ICGEM file")
    if not coeffs:
        raise ICGEMError(f"{path}: no coefficient lines (gfc/gfct) after the header")
    top = max(n for n, _ in coeffs)
    if top < nmax and not zero_fill:
        raise ICGEMError(f"{path}: header max_degree {nmax} but coefficients only to degree {top} "
                         f"(pass zero_fill=True to read the missing ones as zero)")
    missing = [(n, m) for n in range(2, nmax + 1) for m in range(n + 1) if (n, m) not in coeffs]
    if missing and not zero_fill:
        shown = ", ".join(f"({n}, {m})" for n, m in missing[:5]) + (" ..." if len(missing) > 5 else "")
        raise ICGEMError(f"{path}: {len(missing)} coefficients missing below degree {nmax}: {shown} "
                         f"(pass zero_fill=True to read them as zero)")
    C = np.zeros((nmax + 1, nmax + 1))
    S = np.zeros((nmax + 1, nmax + 1))
    if (0, 0) not in coeffs:
        C[0, 0] = 1.0
    for (n, m), (c, s_, _ln) in coeffs.items():
        C[n, m], S[n, m] = c, s_
    if epoch_year is not None:
        # time-variable terms relative to the gfct reference epoch (simplified: epoch given in years)
        for key, n, m, c, s_, parts in timevar:
            if key in ("trnd", "dot"):
                ref = _gfct_year(parts, 7)
                C[n, m] += c * (epoch_year - ref) if ref is not None else 0.0
                S[n, m] += s_ * (epoch_year - ref) if ref is not None else 0.0
            else:
                period = float(parts[-1])
                ph = 2 * np.pi * epoch_year / period
                f = np.sin(ph) if key == "asin" else np.cos(ph)
                C[n, m] += c * f
                S[n, m] += s_ * f
    norm = header.get("norm", "fully_normalized").lower()
    if norm == "unnormalized":
        for n in range(nmax + 1):
            for m in range(n + 1):
                f = _norm_factor(n, m)
                C[n, m] /= f
                S[n, m] /= f
    elif norm != "fully_normalized":
        raise ICGEMError(f"{path}: unsupported norm {norm!r}")
    return _Raw(header, C, S, nmax)


def _gfct_year(parts, idx):
    try:
        t = parts[idx]
        return int(t[:4]) + (int(t[4:6]) - 1) / 12.0
    except (IndexError, ValueError):
        return None


def _norm_factor(n, m):
    """N_nm with P_bar = N_nm P (P unnormalised, no Condon-Shortley phase)."""
    return math.sqrt((2 - (m == 0)) * (2 * n + 1) * math.exp(math.lgamma(n - m + 1) - math.lgamma(n + m + 1)))


# ============================================================================ tables for the kernels


def _build_tables(C, S, N, M):
    """Column-wise recursion coefficients and coefficient products.

    Columns j = 1..M+2, rows nu = j..N+2, flattened; ``off[j]`` is the index of (nu=j, j).
    rec[:,0:2] = a_nu_j, b_nu_j;  ca[:,0:6] = P1c P1s P3c P3s P4c P4s (acceleration);
    cg[:,0:6] = P5c P5s P6c P6s P7c P7s (gradient only).  With m the order of the
    coefficient and n its degree (k = 1/2 for m = 0, else 1):

    * P1 = j (C, S)_{nu, j}
    * P3 = q1 (C, S)_{nu, j-1},    q1 = sqrt(k (n-m)(n+m+1))
    * P4 = q2 (C, S)_{nu-1, j-1},  q2 = sqrt(k (2n+1)/(2n+3) (n+m+1)(n+m+2))
    * P5 = q5 (C, S)_{nu, j-2},    q5 = sqrt(k (n-m)(n-m-1)(n+m+1)(n+m+2))
    * P6 = q6 (C, S)_{nu-1, j-2},  q6 = sqrt(k (2n+1)/(2n+3) (n-m)(n+m+1)(n+m+2)(n+m+3))
    * P7 = q7 (C, S)_{nu-2, j-2},  q7 = sqrt(k (2n+1)/(2n+5) (n+m+1)(n+m+2)(n+m+3)(n+m+4))
    """
    J = M + 2
    off = np.zeros(J + 2, np.int64)
    for j in range(1, J + 1):
        off[j + 1] = off[j] + (N + 3 - j)
    size = int(off[J + 1])
    rec = np.zeros((size, 2))
    ca = np.zeros((size, 6))
    cg = np.zeros((size, 6))
    Cp = np.zeros((N + 3, M + 3))
    Sp = np.zeros((N + 3, M + 3))
    Cp[:N + 1, :M + 1] = C[:N + 1, :M + 1]
    Sp[:N + 1, :M + 1] = S[:N + 1, :M + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        for j in range(1, J + 1):
            nu = np.arange(j, N + 3, dtype=float)
            sl = slice(off[j], off[j + 1])
            a = np.sqrt((2 * nu + 1) * (2 * nu - 1) / ((nu - j) * (nu + j)))
            b = np.sqrt((2 * nu + 1) * (nu + j - 1) * (nu - j - 1) / ((nu - j) * (nu + j) * (2 * nu - 3)))
            a[0] = 0.0
            b[:2] = 0.0
            rec[sl, 0], rec[sl, 1] = a, b
            iv = nu.astype(int)

            def coef(n_idx, m):
                ok = (n_idx >= m) & (n_idx >= 0) & (m <= M)
                nn = np.where(ok, n_idx, 0)
                return np.where(ok, Cp[nn, m], 0.0), np.where(ok, Sp[nn, m], 0.0)

            if j <= M:
                c, s = coef(iv, j)
                ca[sl, 0], ca[sl, 1] = j * c, j * s
            m = j - 1
            k = 0.5 if m == 0 else 1.0
            if m <= M:
                c, s = coef(iv, m)
                q1 = np.sqrt(k * (nu - m) * (nu + m + 1))
                ca[sl, 2], ca[sl, 3] = q1 * c, q1 * s
                n = nu - 1
                c, s = coef(iv - 1, m)
                q2 = np.sqrt(np.maximum(k * (2 * n + 1) / (2 * n + 3) * (n + m + 1) * (n + m + 2), 0.0))
                ca[sl, 4], ca[sl, 5] = q2 * c, q2 * s
            m = j - 2
            if j >= 2 and m <= M:
                k = 0.5 if m == 0 else 1.0
                c, s = coef(iv, m)
                q5 = np.sqrt(np.maximum(k * (nu - m) * (nu - m - 1) * (nu + m + 1) * (nu + m + 2), 0.0))
                cg[sl, 0], cg[sl, 1] = q5 * c, q5 * s
                n = nu - 1
                c, s = coef(iv - 1, m)
                q6 = np.sqrt(np.maximum(k * (2 * n + 1) / (2 * n + 3) * (n - m) * (n + m + 1) * (n + m + 2) * (n + m + 3), 0.0))
                cg[sl, 2], cg[sl, 3] = q6 * c, q6 * s
                n = nu - 2
                c, s = coef(iv - 2, m)
                q7 = np.sqrt(np.maximum(k * (2 * n + 1) / (2 * n + 5) * (n + m + 1) * (n + m + 2) * (n + m + 3) * (n + m + 4), 0.0))
                cg[sl, 4], cg[sl, 5] = q7 * c, q7 * s
    for arr in (rec, ca, cg):
        arr[~np.isfinite(arr)] = 0.0
    return off, rec, ca, cg


# ============================================================================ compiled kernels

_jit = kernel_jit


@_jit
def _accel_column(j, nlast, seed, uq, rho2, off, rec, ca):
    """Run the recursion down column j (rows j..nlast) from its sectorial seed and
    return the six acceleration sums (P1c, P1s, P3c, P3s, P4c, P4s) . R_nu."""
    base = off[j] - j
    i = base + j
    rm2 = 0.0
    rm1 = seed
    t1c = ca[i, 0] * rm1
    t1s = ca[i, 1] * rm1
    t3c = ca[i, 2] * rm1
    t3s = ca[i, 3] * rm1
    t4c = ca[i, 4] * rm1
    t4s = ca[i, 5] * rm1
    for nu in range(j + 1, nlast + 1):
        i = base + nu
        rv = rec[i, 0] * uq * rm1 - rec[i, 1] * rho2 * rm2
        t1c += ca[i, 0] * rv
        t1s += ca[i, 1] * rv
        t3c += ca[i, 2] * rv
        t3s += ca[i, 3] * rv
        t4c += ca[i, 4] * rv
        t4s += ca[i, 5] * rv
        rm2 = rm1
        rm1 = rv
    return t1c, t1s, t3c, t3s, t4c, t4s


@_jit
def _point_geometry(x, y, z, R):
    """Direction cosines s, t, u; c = cos(latitude); (wc, ws) = (cos, sin) of the longitude
    (1, 0 at the poles, where the longitude only multiplies zeros); rho = R/r and its uses."""
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    s, t, u = x / r, y / r, z / r
    c = math.sqrt(s * s + t * t)
    if c > 0.0:
        wc, ws = s / c, t / c
    else:
        wc, ws = 1.0, 0.0
    rho = R / r
    return r2, r, s, t, u, c, wc, ws, rho, u * rho, rho * rho, r / R


@_jit
def field_acceleration(x, y, z, gm, R, N, M, off, rec, ca, out):
    """Acceleration at one ITRF point (into out[0:3])."""
    r2, r, s, t, u, c, wc, ws, rho, uq, rho2, inv_rho = _point_geometry(x, y, z, R)
    a1 = 0.0
    a2 = 0.0
    a3 = 0.0
    a4 = 0.0
    cj, sj = 1.0, 0.0          # cos/sin((j-1) lambda)
    seed = SCALE * rho * math.sqrt(3.0)   # R_11 (scaled, without mu/r)
    nlast = N + 1
    for j in range(1, M + 2):
        if j > 1:
            seed = seed * math.sqrt((2.0 * j + 1.0) / (2.0 * j)) * c * rho
            if seed == 0.0:
                break
        t1c, t1s, t3c, t3s, t4c, t4s = _accel_column(j, nlast, seed, uq, rho2, off, rec, ca)
        a1 += cj * t1c + sj * t1s
        a2 += cj * t1s - sj * t1c
        a3 += cj * t3c + sj * t3s
        a4 -= inv_rho * (cj * t4c + sj * t4s)
        cj, sj = cj * wc - sj * ws, sj * wc + cj * ws
    f = gm / (r2 * SCALE)
    out[0] = f * (a1 + a4 * s)
    out[1] = f * (a2 + a4 * t)
    out[2] = f * (a3 + a4 * u)


@_jit
def field_acceleration_and_gradient(x, y, z, gm, R, N, M, off, rec, ca, cg, out, hess):
    """Acceleration (out) and gradient (hess, 3x3) at one ITRF point."""
    r2, r, s, t, u, c, wc, ws, rho, uq, rho2, inv_rho = _point_geometry(x, y, z, R)
    a1 = a2 = a3 = a4 = 0.0
    a11 = a12 = a13 = a23 = a14 = a24 = a33 = a34 = a44 = 0.0
    # ---- column j = 1 (acceleration only), c^0
    t1c, t1s, t3c, t3s, t4c, t4s = _accel_column(1, N + 1, SCALE * rho * math.sqrt(3.0), uq, rho2, off, rec, ca)
    a1 += t1c
    a2 += t1s
    a3 += t3c
    a4 -= inv_rho * t4c
    # ---- columns j >= 2 with c^(j-2) scaling: gradient directly, acceleration times c
    cjm2, sjm2 = 1.0, 0.0                   # cos/sin((j-2) lambda)
    seed = SCALE * rho * math.sqrt(3.0)      # sectorial of column 1 (c^0) -> column 2: times sqrt(5/4) rho
    for j in range(2, M + 3):
        if j == 2:
            seed = seed * math.sqrt(5.0 / 4.0) * rho
        else:
            seed = seed * math.sqrt((2.0 * j + 1.0) / (2.0 * j)) * c * rho
            if seed == 0.0:
                break
        base = off[j] - j
        t1c = t1s = t3c = t3s = t4c = t4s = 0.0
        t5c = t5s = t6c = t6s = t7c = t7s = 0.0
        rm2 = 0.0
        rm1 = seed
        for nu in range(j, N + 3):
            i = base + nu
            if nu == j:
                rv = seed
            else:
                rv = rec[i, 0] * uq * rm1 - rec[i, 1] * rho2 * rm2
                rm2 = rm1
                rm1 = rv
            t1c += ca[i, 0] * rv
            t1s += ca[i, 1] * rv
            t3c += ca[i, 2] * rv
            t3s += ca[i, 3] * rv
            t4c += ca[i, 4] * rv
            t4s += ca[i, 5] * rv
            t5c += cg[i, 0] * rv
            t5s += cg[i, 1] * rv
            t6c += cg[i, 2] * rv
            t6s += cg[i, 3] * rv
            t7c += cg[i, 4] * rv
            t7s += cg[i, 5] * rv
        jm1 = j - 1.0
        # gradient terms, angle (j-2) lambda
        a11 += jm1 * (cjm2 * t1c + sjm2 * t1s)
        a12 += jm1 * (cjm2 * t1s - sjm2 * t1c)
        a13 += jm1 * (cjm2 * t3c + sjm2 * t3s)
        a23 += jm1 * (cjm2 * t3s - sjm2 * t3c)
        a14 -= jm1 * inv_rho * (cjm2 * t4c + sjm2 * t4s)
        a24 -= jm1 * inv_rho * (cjm2 * t4s - sjm2 * t4c)
        a33 += cjm2 * t5c + sjm2 * t5s
        a34 -= inv_rho * (cjm2 * t6c + sjm2 * t6s)
        a44 += inv_rho * inv_rho * (cjm2 * t7c + sjm2 * t7s)
        # acceleration terms, angle (j-1) lambda, times c
        cj1 = cjm2 * wc - sjm2 * ws
        sj1 = sjm2 * wc + cjm2 * ws
        a1 += c * (cj1 * t1c + sj1 * t1s)
        a2 += c * (cj1 * t1s - sj1 * t1c)
        a3 += c * (cj1 * t3c + sj1 * t3s)
        a4 -= c * inv_rho * (cj1 * t4c + sj1 * t4s)
        cjm2, sjm2 = cj1, sj1
    f = gm / (r2 * SCALE)
    out[0] = f * (a1 + a4 * s)
    out[1] = f * (a2 + a4 * t)
    out[2] = f * (a3 + a4 * u)
    g = gm / (r2 * r * SCALE)
    b0, b1, b2 = a14 * g, a24 * g, a34 * g
    d = a4 * g
    e0, e1, e2 = s, t, u
    h44 = a44 * g
    hess[0, 0] = a11 * g + 2 * b0 * e0 + h44 * e0 * e0 + d
    hess[1, 1] = -a11 * g + 2 * b1 * e1 + h44 * e1 * e1 + d
    hess[2, 2] = a33 * g + 2 * b2 * e2 + h44 * e2 * e2 + d
    hess[0, 1] = hess[1, 0] = a12 * g + b0 * e1 + e0 * b1 + h44 * e0 * e1
    hess[0, 2] = hess[2, 0] = a13 * g + b0 * e2 + e0 * b2 + h44 * e0 * e2
    hess[1, 2] = hess[2, 1] = a23 * g + b1 * e2 + e1 * b2 + h44 * e1 * e2


@_jit
def _accel_point(r, gm, R, N, M, off, rec, ca, out):
    """One point, with the checks of ``_check_positions`` (False: not finite or deep inside the Earth)."""
    x, y, z = r[0], r[1], r[2]
    rr = math.sqrt(x * x + y * y + z * z)
    if not (math.isfinite(rr) and rr >= 0.5 * R):
        return False
    field_acceleration(x, y, z, gm, R, N, M, off, rec, ca, out)
    return True


@_jit
def _accel_many(pos, gm, R, N, M, off, rec, ca, out):
    for k in range(pos.shape[0]):
        field_acceleration(pos[k, 0], pos[k, 1], pos[k, 2], gm, R, N, M, off, rec, ca, out[k])


@_jit
def _accel_grad_many(pos, gm, R, N, M, off, rec, ca, cg, out, hess):
    for k in range(pos.shape[0]):
        field_acceleration_and_gradient(pos[k, 0], pos[k, 1], pos[k, 2], gm, R, N, M, off, rec, ca, cg, out[k], hess[k])


# ============================================================================ reference implementation


@_jit
def coefficient_partials_at(x, y, z, gm, R, coef, out):
    """d acceleration / d coefficient at one ITRF point, into out (3, k).

    ``coef`` (k, 3) int rows (0 for C or 1 for S, n, m).  The acceleration is linear in the
    coefficients: each column is the module doc's a1..a4 sums with a single unit coefficient,
    from plain derived Legendre functions of the columns needed (fine to degree ~300).
    """
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    s, t, u = x / r, y / r, z / r
    nmax = 0
    mmax = 0
    for k in range(coef.shape[0]):
        nmax = max(nmax, coef[k, 1])
        mmax = max(mmax, coef[k, 2])
    need = np.zeros(mmax + 2, np.bool_)
    for k in range(coef.shape[0]):
        need[coef[k, 2]] = True
        need[coef[k, 2] + 1] = True
    A = np.zeros((nmax + 2, mmax + 2))
    sect = 1.0
    for c in range(0, mmax + 2):
        if c == 1:
            sect = math.sqrt(3.0)
        elif c > 1:
            sect *= math.sqrt((2.0 * c + 1.0) / (2.0 * c))
        if not need[c] or c > nmax + 1:
            continue
        A[c, c] = sect
        for n in range(c + 1, nmax + 2):
            a = math.sqrt((2.0 * n + 1) * (2.0 * n - 1) / ((n - c) * (n + c)))
            v = a * u * A[n - 1, c]
            if n - c > 1:
                b = math.sqrt((2.0 * n + 1) * (n + c - 1) * (n - c - 1) / ((n - c) * (n + c) * (2.0 * n - 3)))
                v -= b * A[n - 2, c]
            A[n, c] = v
    rm = np.empty(mmax + 2)
    im = np.empty(mmax + 2)
    rm[0], im[0] = 1.0, 0.0
    for m in range(1, mmax + 2):
        rm[m] = rm[m - 1] * s - im[m - 1] * t
        im[m] = rm[m - 1] * t + im[m - 1] * s
    rr = R / r
    rho_n = np.empty(nmax + 1)
    rho_n[0] = gm / r2
    for n in range(1, nmax + 1):
        rho_n[n] = rho_n[n - 1] * rr
    for k in range(coef.shape[0]):
        isc = coef[k, 0] == 0
        n = coef[k, 1]
        m = coef[k, 2]
        cc = 1.0 if isc else 0.0
        ss = 1.0 - cc
        rho = rho_n[n]
        D = cc * rm[m] + ss * im[m]
        a1 = 0.0
        a2 = 0.0
        if m > 0:
            a1 = rho * m * A[n, m] * (cc * rm[m - 1] + ss * im[m - 1])
            a2 = rho * m * A[n, m] * (ss * rm[m - 1] - cc * im[m - 1])
        kk = 0.5 if m == 0 else 1.0
        q1 = math.sqrt(kk * (n - m) * (n + m + 1))
        q2 = math.sqrt(kk * (2.0 * n + 1) / (2.0 * n + 3) * (n + m + 1) * (n + m + 2))
        a3 = rho * q1 * A[n, m + 1] * D
        a4 = -rho * q2 * A[n + 1, m + 1] * D
        out[0, k] = a1 + a4 * s
        out[1, k] = a2 + a4 * t
        out[2, k] = a3 + a4 * u


def coefficient_codes(coefficients):
    """[('C'|'S', n, m), ...] as the (k, 3) int array of :func:`coefficient_partials_at`."""
    return np.array([(0 if k.upper() == "C" else 1, n, m) for k, n, m in coefficients], np.int64).reshape(-1, 3)


def derived_legendre(u, nmax):
    """Fully normalised derived Legendre functions Abar[n, m](u) = Pbar_nm(u) / cos^m(phi), n <= nmax."""
    A = np.zeros((nmax + 2, nmax + 2))
    A[0, 0] = 1.0
    for n in range(1, nmax + 1):
        A[n, n] = math.sqrt(3.0) if n == 1 else math.sqrt((2 * n + 1) / (2 * n)) * A[n - 1, n - 1]
        for m in range(0, n):
            a = math.sqrt((2 * n + 1) * (2 * n - 1) / ((n - m) * (n + m)))
            b = math.sqrt((2 * n + 1) * (n + m - 1) * (n - m - 1) / ((n - m) * (n + m) * (2 * n - 3))) if n - m > 1 else 0.0
            A[n, m] = a * u * A[n - 1, m] - (b * A[n - 2, m] if n >= 2 else 0.0)
    return A


def acceleration_reference(r_itrf, gm, radius, C, S, degree, order):
    """Readable Pines evaluation (module doc equations), numpy, one point.

    Uses plain normalised derived Legendre functions Abar_nm(u) and
    (s + j t)^m; fine to degree ~300 (overflows near the poles beyond that).
    """
    x, y, z = (float(v) for v in r_itrf)
    r = math.sqrt(x * x + y * y + z * z)
    s, t, u = x / r, y / r, z / r
    N, M = degree, order
    A = derived_legendre(u, N + 1)              # Abar[n, m] for n <= N+1, m <= N+2
    zc = (s + 1j * t) ** np.arange(N + 2)       # r_m + j i_m
    rm, im = zc.real, zc.imag
    a1 = a2 = a3 = a4 = 0.0
    for n in range(0, N + 1):
        rho_n = gm / r * (radius / r) ** n
        for m in range(0, min(n, M) + 1):
            c, s_ = C[n, m], S[n, m]
            k = 0.5 if m == 0 else 1.0
            D = c * rm[m] + s_ * im[m]
            if m > 0:
                E = c * rm[m - 1] + s_ * im[m - 1]
                F = s_ * rm[m - 1] - c * im[m - 1]
                a1 += rho_n * m * A[n, m] * E
                a2 += rho_n * m * A[n, m] * F
            q1 = math.sqrt(k * (n - m) * (n + m + 1))
            q2 = math.sqrt(k * (2 * n + 1) / (2 * n + 3) * (n + m + 1) * (n + m + 2))
            a3 += rho_n * q1 * A[n, m + 1] * D
            a4 -= rho_n * q2 * A[n + 1, m + 1] * D
    return np.array([a1 + a4 * s, a2 + a4 * t, a3 + a4 * u]) / r


def potential_reference(r_itrf, gm, radius, C, S, degree, order):
    """Gravitational potential U [m^2/s^2] (positive, central term included), Pines form (eq. 2.5)."""
    x, y, z = (float(v) for v in r_itrf)
    r = math.sqrt(x * x + y * y + z * z)
    s, t, u = x / r, y / r, z / r
    N = degree
    A = derived_legendre(u, N)
    zc = (s + 1j * t) ** np.arange(N + 1)
    U = 0.0
    for n in range(N + 1):
        for m in range(min(n, order) + 1):
            U += (radius / r) ** n * A[n, m] * (C[n, m] * zc[m].real + S[n, m] * zc[m].imag)
    return gm / r * U


# ============================================================================ public class


@dataclass
class GravityField:
    """A truncated spherical-harmonic field with fully normalised coefficients.

    Attributes: ``gm``, ``radius``, ``C``, ``S`` ((N+1,N+1) arrays), ``degree``,
    ``order``, ``name``, ``tide_system`` and ``synthetic_from`` (first synthetic
    degree, or None when every coefficient is real).
    """
    gm: float
    radius: float
    C: np.ndarray
    S: np.ndarray
    degree: int
    order: int
    name: str = "field"
    tide_system: str = "unknown"
    synthetic_from: int | None = None
    _tables: tuple = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------ construction
    @classmethod
    def from_icgem(cls, path, degree: int | None = None, order: int | None = None, *,
                   synthetic: bool = False, seed: int = 1, epoch_year: float | None = None,
                   zero_fill: bool = False) -> "GravityField":
        """Load an ICGEM ``.gfc`` file, truncated to ``degree`` x ``order``.

        A degree above the file's maximum is an error unless ``synthetic=True``,
        which extends the field with seeded Kaula-rule coefficients
        (rms 1e-5/n^2 per coefficient) and labels it so in ``name``.
        A bare file name is looked up in the shipped ``data/gravity`` folder.  Coefficients missing
        from the file are an error unless ``zero_fill=True``.
        """
        for label, v in (("degree", degree), ("order", order)):
            if v is not None and (isinstance(v, bool) or not float(v).is_integer() or v < 0):
                raise ValueError(f"gravity field {label} must be a non-negative integer, got {v!r}")
        p = Path(path)
        if not p.exists() and (DATA_DIR / "gravity" / p.name).exists():
            p = DATA_DIR / "gravity" / p.name
        if not p.exists():
            raise FileNotFoundError(f"gravity field file not found: {path}")
        raw = _parse_icgem(p, epoch_year, zero_fill)
        gm = float(raw.header["earth_gravity_constant"].replace("D", "E"))
        radius = float(raw.header["radius"].replace("D", "E"))
        name = raw.header.get("modelname", p.stem)
        N = raw.nmax if degree is None else int(degree)
        M = N if order is None else int(order)
        if M > N or N < 0 or M < 0:
            raise ValueError(f"order {M} must be within 0..degree {N}")
        C, S = raw.C, raw.S
        synth_from = None
        if N > raw.nmax:
            if not synthetic:
                raise ValueError(f"{p.name}: degree {N} requested but the field ends at {raw.nmax}; "
                                 f"pass synthetic=True to extend it with Kaula-rule coefficients")
            C, S = kaula_extend(C, S, N, seed=seed)
            synth_from = raw.nmax + 1
            name = f"{name}+Kaula[{raw.nmax + 1}..{N}, seed {seed}] (synthetic)"
        return cls(gm, radius, C[:N + 1, :N + 1].copy(), S[:N + 1, :N + 1].copy(), N, M, name,
                   raw.header.get("tide_system", "unknown"), synth_from)

    def truncated(self, degree: int, order: int | None = None) -> "GravityField":
        order = degree if order is None else order
        if degree > self.degree or order > min(degree, self.order):
            raise ValueError(f"cannot truncate a {self.degree}x{self.order} field to {degree}x{order}")
        return GravityField(self.gm, self.radius, self.C[:degree + 1, :degree + 1].copy(),
                            self.S[:degree + 1, :degree + 1].copy(), degree, order, self.name,
                            self.tide_system, self.synthetic_from if self.synthetic_from and self.synthetic_from <= degree else None)

    def with_constants(self, gm: float, radius: float, rescale: bool = False) -> "GravityField":
        """Copy with another GM and reference radius.

        ``rescale=True`` rescales the coefficients so that the potential is unchanged
        (C' = C (GM/GM') (R/R')^n); ``rescale=False`` keeps the coefficients, which is
        what a study that states its own constants (the GRM study's Table 2.4) means.
        """
        C, S = self.C.copy(), self.S.copy()
        if rescale:
            n = np.arange(self.degree + 1)[:, None]
            f = (self.gm / gm) * (self.radius / radius) ** n
            C *= f
            S *= f
        return GravityField(gm, radius, C, S, self.degree, self.order, f"{self.name} (GM {gm:.9e}, R {radius:.1f})",
                            self.tide_system, self.synthetic_from)

    def with_coefficients(self, updates: dict) -> "GravityField":
        """Copy with {('C'|'S', n, m): value} replaced (used by estimators)."""
        C, S = self.C.copy(), self.S.copy()
        for (kind, n, m), v in updates.items():
            (C if kind.upper() == "C" else S)[n, m] = v
        return GravityField(self.gm, self.radius, C, S, self.degree, self.order, self.name,
                            self.tide_system, self.synthetic_from)

    @property
    def tables(self):
        if self._tables is None:
            self._tables = _build_tables(self.C, self.S, self.degree, self.order)
        return self._tables

    # ------------------------------------------------------------ evaluation
    def acceleration(self, r_itrf):
        """Acceleration [m/s^2] (central term included) at (3,) or (N,3) ITRF positions."""
        if type(r_itrf) is np.ndarray and r_itrf.shape == (3,) and r_itrf.dtype == np.float64:
            # one point: straight into the compiled kernel, which checks the position itself
            t = self.tables
            out = np.empty(3)
            if not _accel_point(r_itrf, self.gm, self.radius, self.degree, self.order, t[0], t[1], t[2], out):
                _check_positions(r_itrf[None, :], self.radius)
            return out
        pos = np.ascontiguousarray(np.atleast_2d(np.asarray(r_itrf, dtype=float)))
        _check_positions(pos, self.radius)
        out = np.empty_like(pos)
        off, rec, ca, _ = self.tables
        _accel_many(pos, self.gm, self.radius, self.degree, self.order, off, rec, ca, out)
        return out[0] if np.ndim(r_itrf) == 1 else out

    def acceleration_and_gradient(self, r_itrf):
        """(acceleration, gradient d a / d r) at (3,) or (N,3) ITRF positions."""
        pos = np.ascontiguousarray(np.atleast_2d(np.asarray(r_itrf, dtype=float)))
        _check_positions(pos, self.radius)
        out = np.empty_like(pos)
        hess = np.empty((pos.shape[0], 3, 3))
        off, rec, ca, cg = self.tables
        _accel_grad_many(pos, self.gm, self.radius, self.degree, self.order, off, rec, ca, cg, out, hess)
        if np.ndim(r_itrf) == 1:
            return out[0], hess[0]
        return out, hess

    def gradient(self, r_itrf):
        """Gravity gradient tensor d a / d r [1/s^2], (3,3) or (N,3,3)."""
        return self.acceleration_and_gradient(r_itrf)[1]

    def coefficient_partials(self, r_itrf, coefficients):
        """d acceleration / d coefficient for [('C'|'S', n, m), ...]: (3,k) or (N,3,k).

        The acceleration is linear in the coefficients, so each column is the
        acceleration of a field holding only that coefficient, set to one.
        """
        pos = np.atleast_2d(np.asarray(r_itrf, float))
        cols = []
        for kind, n, m in coefficients:
            if n > self.degree or m > min(n, self.order):
                raise ValueError(f"coefficient {kind}{n},{m} is outside the {self.degree}x{self.order} field")
            unit = _unit_field(self.gm, self.radius, kind.upper(), n, m)
            cols.append(unit.acceleration(pos))
        res = np.stack(cols, axis=-1) if cols else np.zeros(pos.shape + (0,))
        return res[0] if np.ndim(r_itrf) == 1 else res

    def __str__(self):
        return f"{self.name} {self.degree}x{self.order}"


_UNIT_CACHE: dict = {}


def _unit_field(gm, radius, kind, n, m):
    key = (gm, radius, kind, n, m)
    f = _UNIT_CACHE.get(key)
    if f is None:
        C = np.zeros((n + 1, n + 1))
        S = np.zeros((n + 1, n + 1))
        (C if kind == "C" else S)[n, m] = 1.0
        f = GravityField(gm, radius, C, S, n, m, f"unit {kind}{n},{m}")
        _UNIT_CACHE[key] = f
    return f


def _check_positions(pos, radius):
    if not np.all(np.isfinite(pos)):
        raise ValueError("gravity: non-finite position")
    rr = np.sqrt(np.sum(pos * pos, axis=1))
    if np.any(rr < 0.5 * radius):
        raise ValueError(f"gravity: position at r = {rr.min():.1f} m is deep inside the Earth")


def kaula_extend(C, S, degree, seed=1, amplitude=1e-5):
    """Extend coefficient arrays to ``degree`` with N(0, (amplitude/n^2)^2) coefficients (seeded)."""
    n0 = C.shape[0] - 1
    rng = np.random.default_rng(seed)
    C2 = np.zeros((degree + 1, degree + 1))
    S2 = np.zeros((degree + 1, degree + 1))
    C2[:n0 + 1, :n0 + 1] = C
    S2[:n0 + 1, :n0 + 1] = S
    for n in range(n0 + 1, degree + 1):
        sig = amplitude / n ** 2
        C2[n, :n + 1] = rng.normal(0.0, sig, n + 1)
        S2[n, 1:n + 1] = rng.normal(0.0, sig, n)
    return C2, S2


def load_field(spec: str | os.PathLike = "GGM05S", degree=None, order=None, **kw) -> GravityField:
    """Convenience: a shipped model by name (GGM05S, EGM2008_120, JGM3) or a path."""
    p = Path(spec)
    if p.suffix != ".gfc":
        p = DATA_DIR / "gravity" / f"{spec}.gfc"
    return GravityField.from_icgem(p, degree, order, **kw)
