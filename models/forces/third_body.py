"""Point-mass third bodies: the Sun and the Moon, with the indirect (Earth-acceleration) term.

>>> from models.forces import ThirdBody
>>> ThirdBody("moon").name
'third_body.moon'
"""
from __future__ import annotations

import math

import numpy as np

from models.compiled import kernel_jit

from models.constants import GM_MOON, GM_SUN

from .base import CompiledComponent

__all__ = ["ThirdBody", "third_body_term", "KIND"]

KIND = 2


@kernel_jit
def third_body_term(t, t_sw, r, v, M, sun, moon, mass, omega, par, tab, want, a, Ar, Av, dp):
    """a = GM (d / |d|^3 - s / |s|^3), d = s - r; record ``par = (GM, body)`` (body 0: Sun, 1: Moon)."""
    gm = par[0]
    s = sun if par[1] == 0.0 else moon
    d0, d1, d2 = s[0] - r[0], s[1] - r[1], s[2] - r[2]
    dn2 = d0 * d0 + d1 * d1 + d2 * d2
    dn = math.sqrt(dn2)
    sn = math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2)
    fd = gm / (dn2 * dn)
    fs = gm / (sn * sn * sn)
    a[0] += fd * d0 - fs * s[0]
    a[1] += fd * d1 - fs * s[1]
    a[2] += fd * d2 - fs * s[2]
    if want:
        dd = (d0, d1, d2)
        for i in range(3):
            for j in range(3):
                Ar[i, j] += fd * (3.0 * dd[i] * dd[j] / dn2 - (1.0 if i == j else 0.0))


class ThirdBody(CompiledComponent):
    """Point-mass Sun or Moon."""
    kind = KIND
    term = staticmethod(third_body_term)
    needs_ephemeris = True

    def __init__(self, body: str, gm: float | None = None):
        super().__init__()
        body = body.lower()
        if body not in ("sun", "moon"):
            raise ValueError(f"third body must be 'sun' or 'moon', not {body!r}")
        self.body = body
        self.name = f"third_body.{body}"
        self.gm = float(gm if gm is not None else (GM_SUN if body == "sun" else GM_MOON))
        self.uses_sun = body == "sun"
        self.uses_moon = body == "moon"
        self._watch()

    @classmethod
    def examples(cls, spacecraft):
        return [cls("sun"), cls("moon")]

    def _build_record(self):
        return np.array([self.gm, 0.0 if self.body == "sun" else 1.0]), np.zeros((1, 1))
