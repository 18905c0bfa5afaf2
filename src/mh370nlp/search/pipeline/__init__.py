"""The pipeline's stages (above :mod:`mh370nlp.search.evaluate`): a box's index lattice (:mod:`.lattice`), batches
of trajectories (:mod:`.batching`), basins and their polish (:mod:`.basins`), the consistent region
(:mod:`.region`), the density along the 7th arc (:mod:`.density`), the FL walk (:mod:`.walk`), the NLP tasks
(:mod:`.solves`), the words of its tasks (:mod:`.kinds`), and the coordinator (:mod:`.flow`) with the read-only
report it hands to the outputs (:mod:`.report`).  The method that runs it is
:mod:`mh370nlp.search.methods.pipeline`."""
