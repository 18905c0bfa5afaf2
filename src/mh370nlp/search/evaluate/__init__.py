"""Vectorised evaluation (above :mod:`mh370nlp.search.worker`): the forward model at many points at once
(:mod:`.vectorised`, its result :mod:`.evaluation`), the likelihood (:mod:`.likelihood`) and the screen's
integrator with the task functions that evaluate a batch on a worker (:mod:`.screen`)."""
