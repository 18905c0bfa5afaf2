"""The methods (the top room of :mod:`mh370nlp.search`): the run skeleton they share (:mod:`.run`), the multistart
sweep (:mod:`.multistart`, its starts :mod:`.starts`), the pipeline (:mod:`.pipeline`), the exhaustive method
(:mod:`.exhaustive`) and the comparison of hypotheses (:mod:`.compare`)."""
