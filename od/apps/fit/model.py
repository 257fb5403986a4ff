"""The fit's models: the force model through the toolkit's one builder (the satellite's Cr as a
Parameter specification), and the real-range corrections as modifiers of the measurement layer."""
from __future__ import annotations

import numpy as np

from measurements.modifiers import (CentreOfMass, MendesPavlis, PassBias, ReflectorOffset, Shapiro, StationTides,
                                    Troposphere)
from models.forces import FiniteBurn, Spacecraft
from models.parameters import ParameterSpec

from ..study.forces import SatelliteSpec, build_force_model
from .readers import meteo_of

__all__ = ["force_model", "modifiers"]


def force_model(job, epoch, forces=None, days=30.0):
    """(force model, Earth rotation, ephemeris) of the job's table (or ``forces``, an ablation's) for
    ``days`` from ``epoch`` (the span of the atmosphere's grid and of the empirical intervals)."""
    f = forces or job.forces
    sat = job.sat
    spacecraft = Spacecraft(sat["mass"], sat["area"], sat["area"], sat["name"])
    spec = SatelliteSpec(sat["name"], spacecraft, ParameterSpec(sat["cd"], sat["estimate_cd"], sat["cd_sigma"]),
                         ParameterSpec(sat["cr"], sat["estimate_cr"], sat["cr_sigma"]), np.zeros(6))
    burns = [FiniteBurn(b["time"] - epoch - 0.5 * b["duration_s"], b["time"] - epoch + 0.5 * b["duration_s"],
                        spacecraft=spacecraft, mode="dv", frame="RTN", name=b["name"], estimated=True,
                        dv=b.get("dv_start_m_s", (0.0, 0.0, 0.0)), sigma=1.0) for b in job.burns]
    for burn, b in zip(burns, job.burns):
        for par, sigma in zip(burn.parameters, b["dv_sigma_m_s"]):
            par.sigma = sigma
    model = build_force_model(f, epoch=epoch, satellite=spec, days=days, path=job.path, extra=burns)
    return model, model.rotation, model.ephemeris


def modifiers(job, tr, epoch, eph, corrections=None):
    c = corrections or job.corrections
    mods = []
    if c["troposphere"] == "mendes-pavlis":
        mods.append(MendesPavlis(meteo_of(tr, epoch)))
    elif c["troposphere"] == "marini-murray":
        mods.append(Troposphere())
    if c["station_tides"]:
        mods.append(StationTides(eph))
    if c["shapiro"]:
        mods.append(Shapiro())
    if c["centre_of_mass"] and job.sat["com_offset_m"]:
        mods.append(CentreOfMass(job.sat["com_offset_m"]))
    sat = job.sat
    if c["centre_of_mass"] and (sat["reflector_offset_m"] is not None or sat["estimate_reflector_offset"]):
        mods.append(ReflectorOffset(sat["reflector_offset_m"] or (0.0, 0.0, 0.0), sat["reflector_sigma_m"],
                                    sat["estimate_reflector_offset"]))
    if c["bias"] == "pass":
        mods.append(PassBias(np.unique(tr.passes), c["bias_sigma_m"]))
    return mods
