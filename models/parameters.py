"""Estimable scalars, in the manner of Orekit's ParameterDriver.

A :class:`Parameter` has a name, a value, a scale (the typical size of a
correction, used to normalise the estimation problem), an a-priori sigma and
an ``estimated`` flag.  Force components, measurement models and the clock /
ambiguity bookkeeping all expose their parameters this way, so an estimator
never needs to know what a parameter means.

>>> cd = Parameter("drag.Cd", 2.3, scale=0.1, sigma=1.0, estimated=True)
>>> cd.value += 0.05
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class Parameter:
    name: str
    value: float
    scale: float = 1.0
    sigma: float = math.inf
    estimated: bool = False
    minimum: float = -math.inf
    maximum: float = math.inf
    reference: float = field(default=None)

    def __post_init__(self):
        self.value = float(self.value)
        if self.reference is None:
            self.reference = self.value
        if not (self.scale > 0):
            raise ValueError(f"parameter {self.name}: scale must be positive")

    def set(self, value: float):
        if not math.isfinite(value):
            raise ValueError(f"parameter {self.name}: non-finite value {value}")
        self.value = min(max(float(value), self.minimum), self.maximum)


class ParameterSet:
    """An ordered collection of parameters, addressed by name."""

    def __init__(self, params=()):
        self._p: dict[str, Parameter] = {}
        for p in params:
            self.add(p)

    def add(self, p: Parameter):
        if p.name in self._p and self._p[p.name] is not p:
            raise ValueError(f"duplicate parameter name {p.name!r}")
        self._p[p.name] = p
        return p

    def __getitem__(self, name):
        try:
            return self._p[name]
        except KeyError:
            raise KeyError(f"no parameter {name!r}; known: {', '.join(self._p)}") from None

    def __iter__(self):
        return iter(self._p.values())

    def __len__(self):
        return len(self._p)

    def estimated(self):
        return [p for p in self._p.values() if p.estimated]

    def names(self):
        return list(self._p)
