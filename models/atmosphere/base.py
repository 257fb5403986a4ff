"""The atmosphere interface shared by every density model.

A model offers ``density(t, r_itrf, sun_gcrf=None, r_gcrf=None) -> kg/m^3`` with
``t`` seconds past the model's epoch.  A model whose density is a compiled
function also offers ``kernel_form() -> (kind, par, tab)``: the same function's
kind code (:mod:`models.atmosphere.compiled`), parameter vector and table, so
that the compiled force kernel evaluates exactly what ``density`` evaluates.
Models without one (pymsis, Jacchia-Roberts) return ``None`` and their drag is
evaluated in Python.
"""
from __future__ import annotations

__all__ = ["Atmosphere"]


class Atmosphere:
    """Base class: ``needs_sun`` tells whether ``density`` uses the Sun's position."""
    needs_sun = False

    def density(self, t, r_itrf, sun_gcrf=None, r_gcrf=None) -> float:
        raise NotImplementedError

    def kernel_form(self):
        """(kind, par, tab) of the compiled density, or None when the model is Python only."""
        return None
