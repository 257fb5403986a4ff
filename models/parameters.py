"""Estimable scalars, in the manner of Orekit's ParameterDriver.

A :class:`Parameter` has a name, a value, a scale (the typical size of a
correction, used to normalise the estimation problem), an a-priori sigma and
an ``estimated`` flag.  Force components and measurement modifiers expose their
parameters this way, so an estimator never needs to know what a parameter
means.  Whoever caches a value (a compiled force kernel, a gravity field with
adjusted coefficients) registers an observer and hears of every change, so no
"refresh" call is ever needed.

A value is always finite and within the parameter's bounds: setting one outside them clamps it
(a drag coefficient below zero becomes zero).  A :class:`ParameterSpec` says, in a job or a
constructor, what a parameter is to be: value, estimate flag, a-priori sigma and bounds; a force
component turns it into its Parameter at construction.  A :class:`ParameterSet` is an ordered
collection addressed by name.

>>> cd = Parameter("drag.Cd", 2.3, scale=0.1, sigma=1.0, estimated=True, minimum=0.0)
>>> seen = []
>>> cd.observe(lambda p: seen.append(p.value))
>>> cd.value = 2.5
>>> cd.value = -1.0
>>> seen
[2.5, 0.0]
>>> make_parameter("srp.Cr", ParameterSpec(1.2, estimate=True, sigma=0.5), scale=0.1).estimated
True
"""
from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

__all__ = ["Parameter", "ParameterSet", "ParameterSpec", "make_parameter"]


class Parameter:
    """One estimable scalar.  Compared and hashed by identity (two drivers are never "equal")."""

    __slots__ = ("name", "_value", "scale", "sigma", "estimated", "minimum", "maximum", "reference", "_observers")

    def __init__(self, name: str, value: float, scale: float = 1.0, sigma: float = math.inf,
                 estimated: bool = False, minimum: float = -math.inf, maximum: float = math.inf,
                 reference: float | None = None):
        self.name = name
        if not math.isfinite(float(value)):
            raise ValueError(f"parameter {name}: non-finite value {value}")
        self._value = min(max(float(value), float(minimum)), float(maximum))
        self.scale = float(scale)
        self.sigma = float(sigma)
        self.estimated = bool(estimated)
        self.minimum = float(minimum)
        self.maximum = float(maximum)
        self.reference = self._value if reference is None else float(reference)
        self._observers = []
        if not (self.scale > 0):
            raise ValueError(f"parameter {self.name}: scale must be positive")

    @property
    def value(self) -> float:
        return self._value

    @value.setter
    def value(self, v: float):
        v = float(v)
        if not math.isfinite(v):
            raise ValueError(f"parameter {self.name}: non-finite value {v}")
        v = min(max(v, self.minimum), self.maximum)
        if v != self._value:
            self._value = v
            alive = []
            for ref in self._observers:
                callback = ref()
                if callback is not None:
                    callback(self)
                    alive.append(ref)
            self._observers = alive

    def set(self, value: float):
        """Set a finite value, clamped to [minimum, maximum] (the same as assigning ``value``)."""
        self.value = value

    def observe(self, callback):
        """Call ``callback(parameter)`` after every change of the value.  A bound method is held weakly:
        an observer that is gone (a compiled kernel after its propagation) is dropped, not kept alive."""
        if hasattr(callback, "__self__") and hasattr(callback, "__func__"):
            ref = weakref.WeakMethod(callback)
        else:
            ref = (lambda f: (lambda: f))(callback)
        self._observers.append(ref)

    def __getstate__(self):
        """A copy (pickled to another process) has no observers: they belong to this process."""
        return {k: getattr(self, k) for k in self.__slots__ if k != "_observers"}

    def __setstate__(self, state):
        for k, v in state.items():
            object.__setattr__(self, k, v)
        self._observers = []

    def __repr__(self):
        flag = ", estimated" if self.estimated else ""
        return f"Parameter({self.name!r}, {self._value!r}, scale={self.scale!r}, sigma={self.sigma!r}{flag})"


@dataclass(frozen=True)
class ParameterSpec:
    """What a parameter is to be: its value, whether it is estimated, its a-priori sigma (inf: none)
    and its bounds.  Components take one wherever they take a parameter's value."""
    value: float
    estimate: bool = False
    sigma: float = math.inf
    minimum: float = -math.inf
    maximum: float = math.inf


def make_parameter(name: str, spec, *, scale: float, estimate: bool = False, sigma: float = math.inf,
                   minimum: float = -math.inf, maximum: float = math.inf) -> Parameter:
    """The Parameter ``name`` from ``spec``: a number (the value, with the flags given here) or a
    :class:`ParameterSpec` (its flags win; its bounds narrow the component's own)."""
    if isinstance(spec, ParameterSpec):
        return Parameter(name, spec.value, scale=scale, sigma=spec.sigma, estimated=spec.estimate,
                         minimum=max(minimum, spec.minimum), maximum=min(maximum, spec.maximum))
    return Parameter(name, float(spec), scale=scale, sigma=sigma, estimated=estimate, minimum=minimum,
                     maximum=maximum)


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

    def __contains__(self, name):
        return name in self._p

    def __iter__(self):
        return iter(self._p.values())

    def __len__(self):
        return len(self._p)

    def estimated(self):
        return [p for p in self._p.values() if p.estimated]

    def names(self):
        return list(self._p)
