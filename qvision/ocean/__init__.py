"""Ocean both ways, as a thin layer over the solve pipeline: qvision solvers as
:class:`dimod.Sampler`\\ s (:mod:`.samplers`), penalties as a dimod composite around any
sampler (:mod:`.composite`), and any dimod sampler as a qvision solver (:mod:`.dimod_adapter`)."""
