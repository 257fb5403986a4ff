"""The GPS case of ``od fit``: a low satellite's orbit from its own GPS code and phase.

One module per part: :mod:`.job`, :mod:`.readers` (RINEX, SP3 with clocks, ANTEX, the reference
orbit), :mod:`.model` (forces, the receiver antenna, the observation reductions), :mod:`.fitting`
(preprocessing, kinematic solutions, a-priori orbit, the reduced-dynamic fit), :mod:`.validation`
(residuals per satellite and arc, the reference comparison, the ablation), :mod:`.run` (the stage),
:mod:`.report`, :mod:`.figures`.
"""
