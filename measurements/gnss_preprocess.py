"""Preprocessing of dual-frequency GPS observations: usable data, cycle slips, receiver-clock jumps,
arcs, and phase-smoothed code.

For each satellite the epochs with all four observables (two codes, two phases) form a series that
is cut into arcs wherever

- the data have a gap longer than ``max_gap``;
- the receiver set the loss-of-lock bit of either phase;
- the Melbourne-Wuebbena combination jumps by more than ``mw_cycles`` wide-lane cycles from its
  running mean over the arc (a slip of the wide lane);
- the geometry-free phase steps by more than ``gf_jump`` between two epochs (its second difference
  shows the step and its return; the ionosphere's own change is smooth at 10 s);
- the receiver clock jumps: the phase and code move by the same amount on every satellite at once
  (noted; the epoch clock absorbs it, so no arc is cut).

Arcs shorter than ``min_arc`` seconds are dropped.  Each arc carries one float ambiguity of the
ionosphere-free phase in the dynamic fit; :func:`smoothed_code` gives the code levelled to the
phase over each arc (phase-connected code, noise divided by about sqrt(arc length)).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .container import MeasurementError
from .gnss import LAMBDA_WL, combinations

__all__ = ["Arcs", "find_arcs", "smoothed_code"]


@dataclass
class Arcs:
    """``arc`` (epochs, satellites): arc number, -1 where not used; ``table``: one row per arc
    (satellite column, first and last epoch index, epochs, why it started); ``events``: slips, gaps
    and clock jumps found; ``comb``: the dual-frequency combinations [m]."""

    arc: np.ndarray
    table: list
    events: list
    comb: dict
    elevation_cut: int = 0
    dropped_short: int = 0
    counts: dict = field(default_factory=dict)

    @property
    def used(self) -> np.ndarray:
        return self.arc >= 0


def _gf_slips(gf, jump):
    """Indices where the geometry-free phase steps: a step J between epochs k-1 and k makes the
    second difference +J at k and -J at k+1, where the ionosphere's own change is smooth."""
    if gf.size < 4:
        return []
    e = np.empty(gf.size)
    e[:2] = 0.0
    e[2:] = gf[2:] - 2.0 * gf[1:-1] + gf[:-2]
    nxt = np.append(e[1:], -e[-1:])
    step = (np.abs(e) > jump) & (np.abs(e + nxt) < 0.5 * np.abs(e))
    return [int(k) for k in np.nonzero(step)[0]]


def _mw_slips(mw, cycles):
    """Indices where the Melbourne-Wuebbena value jumps from its running arc mean."""
    out = []
    mean, n = mw[0], 1
    for k in range(1, mw.size):
        if abs(mw[k] - mean) > cycles * LAMBDA_WL:
            out.append(k)
            mean, n = mw[k], 1
        else:
            n += 1
            mean += (mw[k] - mean) / n
    return out


def _clock_jumps(comb, ok, t, threshold):
    """Epochs where code minus phase moves by the same large amount on every satellite."""
    d = np.diff(np.where(ok, comb["PC"] - comb["LC"], np.nan), axis=0)
    both = ok[1:] & ok[:-1]
    med = np.full(d.shape[0], np.nan)
    rows = np.nonzero(both.sum(axis=1) >= 3)[0]
    med[rows] = np.nanmedian(np.where(both[rows], d[rows], np.nan), axis=1)
    return [int(k + 1) for k in np.nonzero(np.abs(med) > threshold)[0]]


def find_arcs(obs, codes=("P1", "P2"), phases=("L1", "L2"), max_gap=60.0, mw_cycles=4.0, gf_jump=0.05,
              min_arc=600.0, clock_jump_m=3.0) -> Arcs:
    """Arcs of continuous dual-frequency tracking in ``obs`` (a :class:`~measurements.rinex.RinexObservations`).

    Refused when the file has none of the observables named, or no epoch with all four."""
    for c in (*codes, *phases):
        if c not in obs.obs:
            raise MeasurementError(f"{obs.path}: no {c} observations (the file has {', '.join(obs.types)})")
    p1, p2, l1, l2 = (obs.obs[c] for c in (*codes, *phases))
    comb = combinations(p1, p2, l1, l2)
    ok = np.isfinite(p1) & np.isfinite(p2) & np.isfinite(l1) & np.isfinite(l2)
    if not ok.any():
        raise MeasurementError(f"{obs.path}: no epoch has dual-frequency code and phase ({', '.join((*codes, *phases))}): "
                               "nothing to process")
    lli = (obs.lli[phases[0]] & 1) | (obs.lli[phases[1]] & 1)
    t = obs.t
    arc = np.full(ok.shape, -1, np.int64)
    table, events = [], []
    for k in _clock_jumps(comb, ok, t, clock_jump_m):
        events.append({"epoch": int(k), "t": float(t[k]), "kind": "receiver clock jump"})
    dropped = 0
    for j in range(ok.shape[1]):
        idx = np.nonzero(ok[:, j])[0]
        if idx.size == 0:
            continue
        cuts = {0: "start"}
        for k in np.nonzero(np.diff(t[idx]) > max_gap)[0] + 1:
            cuts.setdefault(int(k), "gap")
        for k in np.nonzero(lli[idx, j])[0]:
            cuts.setdefault(int(k), "loss of lock")
        bounds = sorted(cuts) + [idx.size]
        pieces = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            seg = np.arange(a, b)
            sub = {a: cuts[a]}
            for k in _mw_slips(comb["MW"][idx[seg], j], mw_cycles):
                sub.setdefault(a + k, "Melbourne-Wuebbena slip")
            for k in _gf_slips(comb["GF"][idx[seg], j], gf_jump):
                sub.setdefault(a + k, "geometry-free slip")
            pieces.extend((s, why) for s, why in sorted(sub.items()))
        starts = [p[0] for p in pieces] + [idx.size]
        for (s, why), e in zip(pieces, starts[1:]):
            rows = idx[s:e]
            if why not in ("start",):
                events.append({"epoch": int(rows[0]), "t": float(t[rows[0]]), "sat": obs.sats[j], "kind": why})
            if t[rows[-1]] - t[rows[0]] < min_arc:
                dropped += 1
                continue
            arc[rows, j] = len(table)
            table.append({"sat": obs.sats[j], "column": j, "first": int(rows[0]), "last": int(rows[-1]),
                          "epochs": int(rows.size), "started_by": why})
    counts = {"dual_frequency": int(ok.sum()), "in_arcs": int((arc >= 0).sum())}
    return Arcs(arc, table, events, comb, dropped_short=dropped, counts=counts)


def smoothed_code(arcs: Arcs) -> np.ndarray:
    """Ionosphere-free code levelled to the phase over each arc: LC + mean(PC - LC) of the arc [m],
    NaN outside arcs."""
    pc, lc = arcs.comb["PC"], arcs.comb["LC"]
    out = np.full(pc.shape, np.nan)
    for a, row in enumerate(arcs.table):
        sel = arcs.arc[:, row["column"]] == a
        j = row["column"]
        d = pc[sel, j] - lc[sel, j]
        out[sel, j] = lc[sel, j] + np.mean(d)
    return out
