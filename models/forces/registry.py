"""The registry of compiled force terms: kind code -> term, for the propagation kernel.

Each compiled force module defines a ``KIND`` code and a term with the common
signature (see :mod:`models.forces.base`); :func:`dispatch` calls the term of a
record's kind.  The gravity field (kind ``gravity.KIND_FIELD``) is evaluated by
the kernel itself, with the field's recursion tables.  A new force adds its
module and one branch here.

>>> sorted(KINDS)
['burn', 'drag', 'empirical', 'field', 'point_mass', 'relativity', 'solid_tides', 'srp', 'third_body']
"""
from __future__ import annotations

from models.compiled import kernel_jit

from . import burns, drag, empirical, gravity, relativity, srp, third_body, tides

__all__ = ["dispatch", "KINDS"]

KINDS = {"field": gravity.KIND_FIELD, "point_mass": gravity.KIND_POINT_MASS, "third_body": third_body.KIND,
         "drag": drag.KIND, "srp": srp.KIND, "empirical": empirical.KIND, "burn": burns.KIND,
         "relativity": relativity.KIND, "solid_tides": tides.KIND}
assert len(set(KINDS.values())) == len(KINDS), "two forces share a kind code"


@kernel_jit
def dispatch(kind, t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp):
    """The registry of compiled terms: one branch per force kind."""
    if kind == gravity.KIND_POINT_MASS:
        gravity.point_mass_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)
    elif kind == third_body.KIND:
        third_body.third_body_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)
    elif kind == drag.KIND:
        drag.drag_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)
    elif kind == srp.KIND:
        srp.srp_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)
    elif kind == empirical.KIND:
        empirical.empirical_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)
    elif kind == burns.KIND:
        burns.burn_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)
    elif kind == relativity.KIND:
        relativity.relativity_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)
    elif kind == tides.KIND:
        tides.solid_tides_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp)
