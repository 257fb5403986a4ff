"""The GRM orbit simulation study (seed 003, chapters 2-3): truth orbits, nominal fit, SST, gravity recovery.

``od grm [JOB]`` runs its stages (:mod:`od.apps.grm.run`); each stage is a module:
:mod:`~od.apps.grm.truth`, :mod:`~od.apps.grm.nominal`, :mod:`~od.apps.grm.sst`,
:mod:`~od.apps.grm.recovery`; the job file is read by :mod:`~od.apps.grm.job`.
"""
