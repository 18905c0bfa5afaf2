"""The outputs of a search (above :mod:`mh370nlp.search.pipeline`): the distinct optima (:mod:`.clusters`), the
summary document (:mod:`.summary`), the tables and maps of solutions (:mod:`.tables`) and the pipeline's
(:mod:`.pipetables`, from its report)."""
