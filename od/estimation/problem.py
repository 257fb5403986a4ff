"""The estimation problem every estimator consumes: force model, parameters and measurements.

A :class:`Problem` holds

* the force model (the same one the simulator uses, configured for estimation);
* a :class:`models.parameters.ParameterSet` of families: the epoch state (six
  Parameters, Cartesian or equinoctial), the force model's estimated parameters,
  and the measurement modifiers' parameters (one ambiguity per phase arc, one
  bias per SLR station, antenna offsets); the receiver clocks, one per GPS epoch,
  are a family of their own that batch least squares eliminates and the filters
  and the factor graph carry as states (:class:`measurements.modifiers.ReceiverClock`);
* the measurements, sorted, of the kinds the problem uses, with their models
  (:mod:`measurements.registry`) and modifiers.

``predict(traj, rows)`` gives the computed values and the design matrix with
respect to the problem's parameters (in ``names`` order; the clock columns are
left to the estimator), ``geometry(traj, rows)`` the values and the partials with
respect to the state at the time tags (what a filter needs).

>>> # problem = Problem(model, x0, measurements, gps=gps)
>>> # solution = BatchLeastSquares(problem).solve()
"""
from __future__ import annotations

import numpy as np

from measurements.modifiers import (AntennaOffset, PassBias, PhaseAmbiguity, RangeBias, ReceiverClock,
                                    SatelliteClockBridge, Troposphere)
from measurements.registry import NAV_KINDS, model_for
from measurements.slr import load_stations
from models.constants import GM_EARTH
from models.elements import cartesian_to_equinoctial, equinoctial_to_cartesian
from models.parameters import Parameter, ParameterSet
from models.propagation import Propagator

__all__ = ["Problem", "DEFAULT_KINDS"]

DEFAULT_KINDS = ("gps_code", "gps_phase", "slr_range") + NAV_KINDS
_CARTESIAN = ("x", "y", "z", "vx", "vy", "vz")
_EQUINOCTIAL = ("a", "h", "k", "p", "q", "lambda")
_DEFAULT_SIGMA = (100.0, 100.0, 100.0, 0.1, 0.1, 0.1)


class Problem:
    """``Problem(model, x0, measurements, gps=..., ...)``.

    ``sigma_x0``: a-priori sigmas of the epoch state (the force parameters use their own
    ``Parameter.sigma``; inf: no a-priori); ``ambiguity_sigma`` [m]; ``slr_bias_sigma``: estimate one
    range bias per SLR station with this a-priori sigma (None: no biases); ``state``: "cartesian" or
    "equinoctial" epoch-state parameters; ``antenna_rtn``: a GNSS antenna offset (RTN, m), estimated
    about that value with a-priori ``antenna_sigma`` [m] when given;
    ``slr_modifiers``: the corrections of laser ranges (default: the Marini-Murray troposphere of
    simulated ranges; real ranges: :class:`measurements.modifiers.MendesPavlis` and the others);
    ``clock_bridge``: estimate the GPS satellite clocks between their records
    (:class:`measurements.modifiers.SatelliteClockBridge`; a dict of its ``times``, ``variance`` and
    ``knots``).
    """

    def __init__(self, model, x0, measurements, *, gps=None, stations=None, kinds=None, satellite=None,
                 sigma_x0=None, ambiguity_sigma=1e3, slr_bias_sigma=None, state="cartesian", t_end=None,
                 propagator_kw=None, antenna_rtn=None, antenna_sigma=None, slr_modifiers=None,
                 clock_bridge=None):
        self.model = model
        self.rotation = model.rotation
        self._options = dict(gps=gps, stations=stations, kinds=kinds, satellite=satellite, sigma_x0=sigma_x0,
                             ambiguity_sigma=ambiguity_sigma, slr_bias_sigma=slr_bias_sigma, state=state, t_end=t_end,
                             propagator_kw=propagator_kw, antenna_rtn=antenna_rtn, antenna_sigma=antenna_sigma,
                             slr_modifiers=slr_modifiers, clock_bridge=clock_bridge)
        self.state = state.lower()
        if self.state not in ("cartesian", "equinoctial"):
            raise ValueError("state must be 'cartesian' or 'equinoctial'")
        self.gm = next((c.field.gm for c in model.components if hasattr(c, "field")), GM_EARTH)
        kinds = kinds or DEFAULT_KINDS
        m = measurements.select(kind=[k for k in kinds if k in set(measurements.kind)])
        sats = sorted(set(str(x) for x in m.sat))
        if satellite is not None:
            if str(satellite) not in sats:
                raise ValueError(f"no measurements of satellite {satellite!r} (the data hold {', '.join(sats)})")
            m = m.select(sat=satellite)
        elif len(sats) > 1:
            raise ValueError(f"the measurements hold several satellites ({', '.join(sats)}): give satellite=... "
                             "for the one this problem estimates")
        self.measurements = m.sorted()
        if not len(self.measurements):
            raise ValueError("no measurements of the kinds this problem uses")
        for kind in dict.fromkeys(self.measurements.kind):
            model_for(kind)
        self.gps = gps
        if gps is None and np.any(np.isin(self.measurements.kind, ["gps_code", "gps_phase"])):
            raise ValueError("GPS measurements need the GPS constellation (gps=...)")
        has_slr = np.any(self.measurements.kind == "slr_range")
        self.stations = (stations if stations is not None else load_stations()) if has_slr else {}
        self.t_end = t_end if t_end is not None else float(self.measurements.t.max()) + 1.0
        outside = np.nonzero((self.measurements.t < 0.0) | (self.measurements.t > self.t_end))[0]
        if outside.size:
            i = outside[0]
            raise ValueError(f"measurement row {i} ({self.measurements.kind[i]} at t = {self.measurements.t[i]:.3f} s) "
                             f"is outside the arc [0, {self.t_end:.3f}] s ({outside.size} rows outside)")
        self.propagator_kw = dict(propagator_kw or {})
        self._state_parameters(np.asarray(x0, float), sigma_x0)
        self._modifiers(ambiguity_sigma, slr_bias_sigma, antenna_rtn, slr_modifiers, antenna_sigma)
        self.clock_bridge = None
        if clock_bridge is not None and np.any(np.isin(self.measurements.kind, SatelliteClockBridge.kinds)):
            self.clock_bridge = SatelliteClockBridge(self.measurements, **clock_bridge)
            self.modifiers.append(self.clock_bridge)
        self.force_parameters = model.estimated_parameters()
        est_mod = [p for mod in self.modifiers for p in mod.parameters if p.estimated]
        self.parameters = ParameterSet(self.state_parameters + self.force_parameters + est_mod)
        self.families = {"state": self.state_parameters, "force": self.force_parameters,
                         "ambiguity": self.ambiguity.parameters,
                         "bias": [p for mod in self.bias_modifiers for p in mod.parameters if p.estimated],
                         "antenna": [p for p in self.antenna.parameters if p.estimated] if self.antenna else [],
                         "clock_bridge": self.clock_bridge.parameters if self.clock_bridge else []}
        plist = list(self.parameters)
        self.names = [p.name for p in plist]
        self._column = {p: i for i, p in enumerate(plist)}
        self.apriori = np.array([p.value for p in plist])
        self.sigma0 = np.array([p.sigma for p in plist])

    # ------------------------------------------------------------ construction
    def _state_parameters(self, x0, sigma_x0):
        if x0.shape != (6,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"the a-priori epoch state must be 6 finite numbers, got {x0}")
        if self.state == "equinoctial":
            x0 = cartesian_to_equinoctial(x0, self.gm)
            sig = (100.0, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4) if sigma_x0 is None else sigma_x0   # a [m], h..lambda [rad]
            names, scales = _EQUINOCTIAL, (1.0, 1e-7, 1e-7, 1e-7, 1e-7, 1e-7)
        else:
            sig = _DEFAULT_SIGMA if sigma_x0 is None else sigma_x0
            names, scales = _CARTESIAN, (1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3)
        self.sigma_x0 = np.asarray(sig, float)
        self.state_parameters = [Parameter(n, v, scale=s, sigma=sg, estimated=True)
                                 for n, v, s, sg in zip(names, x0, scales, self.sigma_x0)]

    def _modifiers(self, ambiguity_sigma, slr_bias_sigma, antenna_rtn, slr_modifiers=None, antenna_sigma=None):
        m = self.measurements
        self.clock = ReceiverClock(m)
        self.ambiguity = PhaseAmbiguity(np.unique(m.arc[m.kind == "gps_phase"]), ambiguity_sigma)
        self.ambiguity_sigma = ambiguity_sigma
        self.bias = None
        self.modifiers = [self.clock, self.ambiguity]
        if np.any(m.kind == "slr_range"):
            # real laser ranges bring their own corrections; simulated ones the Marini-Murray troposphere
            self.modifiers += list(slr_modifiers) if slr_modifiers is not None else [Troposphere()]
            if slr_bias_sigma is not None:
                self.bias = RangeBias(list(dict.fromkeys(m.other[m.kind == "slr_range"])), slr_bias_sigma)
                self.modifiers.append(self.bias)
        self.antenna = None if antenna_rtn is None else (
            AntennaOffset(antenna_rtn) if antenna_sigma is None else AntennaOffset(antenna_rtn, antenna_sigma, True))
        if self.antenna is not None:
            self.modifiers.append(self.antenna)

    def with_measurements(self, measurements=None, start=None, **changes) -> "Problem":
        """The same problem (model, options, a-priori) with other ``measurements`` (default: these),
        started from the Cartesian state ``start`` (default: the current one); ``changes`` replace
        construction options.  The a-priori values stay this problem's: the epoch state's and those of
        every parameter both problems share (the force model's are the same Parameters)."""
        opts = {**self._options, **changes}
        x = self.cartesian()[0] if start is None else np.asarray(start, float)
        pb = Problem(self.model, x, self.measurements if measurements is None else measurements, **opts)
        first = dict(zip(self.parameters, self.apriori))
        pb.apriori = np.array([first.get(q, a) for q, a in zip(pb.parameters, pb.apriori)])
        if pb.state == self.state:
            pb.apriori[:6] = self.apriori[:6]
        return pb

    # ------------------------------------------------------------ values
    @property
    def epoch(self):
        return self.model.epoch

    @property
    def antenna_rtn(self):
        return self.antenna.rtn if self.antenna is not None else None

    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.parameters])

    def set_values(self, x):
        """Set every parameter (force parameters clamped to their bounds, as ``Parameter.set``)."""
        for p, v in zip(self.parameters, x):
            p.set(float(v))

    def cartesian(self, x=None):
        """(Cartesian epoch state, d cartesian / d state parameters) at the parameter vector x."""
        x = self.values() if x is None else np.asarray(x, float)
        if self.state == "cartesian":
            return x[:6].copy(), np.eye(6)
        eq = x[:6]
        J = np.empty((6, 6))
        steps = np.array([1.0, 1e-7, 1e-7, 1e-7, 1e-7, 1e-7])
        for i in range(6):
            d = np.zeros(6)
            d[i] = steps[i]
            J[:, i] = (equinoctial_to_cartesian(eq + d, self.gm) - equinoctial_to_cartesian(eq - d, self.gm)) / (2 * steps[i])
        return equinoctial_to_cartesian(eq, self.gm), J

    def propagate(self, variational=True, t_end=None, **kw):
        """The trajectory from the current epoch state and force parameters."""
        x, _ = self.cartesian()
        opts = {**self.propagator_kw, **kw}
        return Propagator(self.model, **opts).propagate(x, self.t_end if t_end is None else t_end,
                                                        variational=variational)

    # ------------------------------------------------------------ predictions
    def _predict_rows(self, traj, rows, with_parameters, carried=()):
        """Per measurement model (one call for all its kinds): value, H w.r.t. the state at the time tags,
        then the modifiers of each kind, and the columns (row, parameter, partial) the modifiers with
        parameters contribute: all of them ``with_parameters``, else only those in ``carried``."""
        m = self.measurements
        t = m.t[rows]
        kinds = m.kind[rows]
        value = np.empty(rows.size)
        H = np.zeros((rows.size, 6))
        columns = []
        groups = {}
        for kind in dict.fromkeys(kinds):
            groups.setdefault(id(model_for(kind)), (model_for(kind), []))[1].append(kind)
        for model, group_kinds in groups.values():
            kk = np.nonzero(np.isin(kinds, group_kinds))[0]
            pred = model.predict(self, traj, t[kk], rows[kk])
            for mod in self.modifiers:
                if with_parameters or not mod.has_parameters or any(mod is c for c in carried):
                    sel = np.nonzero(np.isin(kinds[kk], mod.kinds))[0]
                    if sel.size:
                        for j, p, d in mod.apply(self, rows[kk], pred, sel):
                            if p in self._column:
                                columns.append((kk[j], p, d))
            value[kk] = pred.value
            H[kk] = pred.H
        return value, H, columns

    def predict(self, traj, rows, partials=True, with_parameters=True, compact=False):
        """(computed (n,), design matrix (n, len(names)) or None) for measurement ``rows``.

        ``traj`` must carry the variational equations when ``partials``.  With
        ``with_parameters=False`` the modifiers that own parameters (ambiguities, biases,
        antenna offsets) are left out: for estimators that carry them themselves.  ``compact``:
        (computed, A, columns) with A holding only the columns the rows touch (the orbit's and
        the modifiers' parameters of these rows), ``columns`` their indices."""
        rows = np.asarray(rows)
        value, H, columns = self._predict_rows(traj, rows, with_parameters)
        if not partials:
            return (value, None, None) if compact else (value, None)
        A_orbit = self._orbit_partials(traj, rows, H)
        n_orbit = A_orbit.shape[1]
        ri, ci, vi = self._triplets(columns)
        cols = np.concatenate([np.arange(n_orbit), np.unique(ci[ci >= n_orbit])]) if compact else None
        A = np.zeros((rows.size, len(self.names) if cols is None else cols.size))
        A[:, :n_orbit] = A_orbit
        np.add.at(A, (ri, ci if cols is None else np.searchsorted(cols, ci)), vi)
        return (value, A, cols) if compact else (value, A)

    def predict_blocks(self, traj, rows):
        """(computed (n,), A_orbit (n, 6 + force parameters), (row, column, partial)): the design
        matrix of ``rows`` as its dense orbit block and the modifiers' columns (ambiguities, clock
        knots, biases: a few entries per row) as coordinate triplets, column indices in ``names``
        order.  Summed, the two are :meth:`predict`'s matrix."""
        rows = np.asarray(rows)
        value, H, columns = self._predict_rows(traj, rows, True)
        A_orbit = self._orbit_partials(traj, rows, H)
        ri, ci, vi = self._triplets(columns)
        orbit = ci < A_orbit.shape[1]
        if orbit.any():
            np.add.at(A_orbit, (ri[orbit], ci[orbit]), vi[orbit])
        return value, A_orbit, (ri[~orbit], ci[~orbit], vi[~orbit])

    def _triplets(self, columns):
        """The modifiers' (rows, parameter, partials) columns as (row, column, partial) arrays."""
        if not columns:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0)
        ri = [np.atleast_1d(j) for j, _, _ in columns]
        ci = [np.full(j.size, self._column[p]) for j, (_, p, _) in zip(ri, columns)]
        vi = [np.broadcast_to(np.asarray(d, float), j.shape) for j, (_, _, d) in zip(ri, columns)]
        return np.concatenate(ri), np.concatenate(ci), np.concatenate(vi)

    def _orbit_partials(self, traj, rows, H):
        """The rows' partials w.r.t. the epoch state (in the problem's representation) and the force
        parameters."""
        A = traj.measurement_partials(self.measurements.t[rows], H)      # (n, 6 + n_force)
        if self.state != "cartesian":
            A[:, :6] = A[:, :6] @ self.cartesian()[1]
        return A

    @property
    def bias_modifiers(self) -> list:
        """The modifiers holding the estimated range biases (per station or per pass)."""
        return [mod for mod in self.modifiers if isinstance(mod, (RangeBias, PassBias))
                and any(p.estimated for p in mod.parameters)]

    def geometry(self, traj, rows, with_parameters=False, carried=None):
        """(computed (n,), H (n, 6) w.r.t. the state at each row's time tag), for filters.

        The modifiers in ``carried`` (filters carry their parameters as states, e.g. the range
        biases) are applied too; then a third item lists their (row, parameter, partial) columns."""
        value, H, columns = self._predict_rows(traj, np.asarray(rows), with_parameters, carried or ())
        if carried is not None:
            return value, H, columns
        return value, H

    # ------------------------------------------------------------ start values
    def phase_minus_code(self, rows=None):
        """Median phase-minus-code difference per phase arc over ``rows`` (default: all): the start
        value of the arc's ambiguity (removes ~100 m biases)."""
        m = self.measurements
        rows = np.arange(len(m)) if rows is None else np.asarray(rows)
        code = {(round(m.t[i], 6), m.other[i]): m.value[i] for i in rows[m.kind[rows] == "gps_code"]}
        diffs = {}
        for i in rows[m.kind[rows] == "gps_phase"]:
            c = code.get((round(m.t[i], 6), m.other[i]))
            if c is not None:
                diffs.setdefault(int(m.arc[i]), []).append(m.value[i] - c)
        return {a: float(np.median(d)) for a, d in diffs.items()}

    def initialise_ambiguities(self):
        """Start (and centre the a-priori of) each arc's ambiguity at its phase-minus-code median."""
        start = self.phase_minus_code()
        for a, p in self.ambiguity.by_arc.items():
            if a in start:
                p.value = start[a]
                self.apriori[self._column[p]] = start[a]

    def column(self, parameter) -> int:
        return self._column[parameter]
