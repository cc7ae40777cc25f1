"""The one solve pipeline: parameters checked once, the size guarded, the problem compiled,
the solver run on what it consumes, the post-processors applied (:mod:`.solve`)."""
