"""One block of rows' share of the normal equations, the receiver clocks of its epochs eliminated.

With the rows of a clock epoch g sharing one clock c_g (no a-priori), eliminating c_g is the
weighted projection P = I - 1 (1'W1)^-1 1'W of each epoch's rows; the reduced normal equations are
(PA)' W (PA) dx = (PA)' W P r.  P is W-self-adjoint (P'W = WP) and idempotent, so
(PA)' W (PB) = (PA)' W B: only one side of a product needs projecting.

A GNSS design matrix is two things: the orbit's columns (epoch state, force parameters, empirical
accelerations up to the block's time), dense; and the modifiers' columns (one ambiguity per phase
arc, the GPS clock knots), each row touching one to three of them.  :func:`add_block` keeps the
second kind sparse: the dense products are those of the orbit's columns alone, the rest are sparse
products, where :func:`add_block_reference` projects one dense matrix of all the block's columns
(:func:`eliminate_clocks`): the readable form, which the tests hold the fast one to.

>>> # r_reduced = add_block(N, b, r, A_orbit, orbit_cols, triplets, w, groups)
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

__all__ = ["eliminate_clocks", "add_block", "add_block_reference", "projection"]


def projection(groups, w):
    """(S, G) of the clock projection P = I - G S of rows with clock ``groups`` (-1: no clock) and
    weights ``w``: S (epochs x rows) the weighted epoch means, G (rows x epochs) the epochs' rows;
    None when no row has a clock."""
    ok = groups >= 0
    if not ok.any():
        return None
    gi = groups[ok]
    ng = int(gi.max()) + 1
    sw = np.bincount(gi, weights=w[ok], minlength=ng)
    inv = 1.0 / np.where(sw > 0, sw, 1)
    rows = np.flatnonzero(ok)
    n = groups.size
    S = sparse.csr_matrix((w[ok] * inv[gi], (gi, rows)), shape=(ng, n))
    G = sparse.csr_matrix((np.ones(rows.size), (rows, gi)), shape=(n, ng))
    return S, G


def eliminate_clocks(r, A, w, groups):
    """Project each clock group's rows off their common clock column (weighted): returns (r', A').

    With c the group's clock, r = A dx + c + e: subtracting the weighted group means
    r' = r - sum(w r) / sum(w) and A' = A - sum(w A) / sum(w) solves for dx exactly as if c
    were estimated with no a-priori."""
    pr = projection(groups, w)
    if pr is None:
        return r, A
    S, G = pr
    r = r - G @ (S @ r)
    if A.shape[1] == 0:
        return r, A
    return r, A - G @ (S @ A)


def add_block_reference(N, b, r, A, cols, w, groups):
    """N[cols, cols] += A'' W A',  b[cols] += A'' W r' with A' = PA, r' = Pr; returns r'."""
    rr, As = eliminate_clocks(r, A, w, groups)
    N[np.ix_(cols, cols)] += As.T @ (As * w[:, None])
    b[cols] += As.T @ (w * rr)
    return rr


def add_block(N, b, r, A_orbit, orbit_cols, triplets, w, groups):
    """:func:`add_block_reference` for the design matrix [A_orbit | L], L the modifiers' columns as
    ``triplets`` (row, column of N, partial); the orbit's columns that are zero in these rows are left
    out.  Returns r' = Pr."""
    n = r.size
    live = np.any(A_orbit != 0.0, axis=0)
    dcols, Ad = orbit_cols[live], A_orbit[:, live]
    ri, ci, vi = triplets
    lcols, local = np.unique(ci, return_inverse=True)
    L = sparse.csr_matrix((vi, (ri, local)), shape=(n, lcols.size))
    pr = projection(groups, w)
    if pr is None:
        rp, Adp, PL = r, Ad, L
    else:
        S, G = pr
        rp = r - G @ (S @ r)
        Adp = Ad - G @ (S @ Ad)
        PL = L - G @ (S @ L)
    WAdp = Adp * w[:, None]
    wr = w * rp
    N[np.ix_(dcols, dcols)] += Adp.T @ WAdp
    b[dcols] += Adp.T @ wr
    if lcols.size:
        Ndl = np.asarray((L.T @ WAdp).T)                                   # (PA_d)' W L
        Nll = (L.T @ sparse.diags(w) @ PL).toarray()                        # L' W PL
        N[np.ix_(dcols, lcols)] += Ndl
        N[np.ix_(lcols, dcols)] += Ndl.T
        N[np.ix_(lcols, lcols)] += 0.5 * (Nll + Nll.T)
        b[lcols] += L.T @ wr
    return rp
