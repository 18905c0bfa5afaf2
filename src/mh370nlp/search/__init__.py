"""The search: where in the space of a hypothesis's parameters the satellite data are met, by six rooms that import
one way only, lowest first (``tests/test_layers.py`` enforces it; docs/architecture.md draws it):

1. :mod:`~mh370nlp.search.engine`: runs tasks with stable ids on an executor (in this process, local worker
   processes, Dask), streams their records, resumes, retries, stops on a signal; knows nothing of MH370;
2. :mod:`~mh370nlp.search.worker`: what a worker keeps and checks: the inputs by content, the setup id, the
   problem as a search solves it, its caches, and the records its NLP tasks make;
3. :mod:`~mh370nlp.search.evaluate`: the vectorised forward model, the likelihood and the screen's integrator;
4. :mod:`~mh370nlp.search.pipeline`: the pipeline's stages (the lattice of a box, basins, region, density, the
   FL walk, the NLP tasks) and the coordinator that chains them;
5. :mod:`~mh370nlp.search.outputs`: the summary, the tables and the pipeline's tables;
6. :mod:`~mh370nlp.search.methods`: the run skeleton every method shares and the methods themselves (multistart,
   pipeline, exhaustive, compare).
"""
