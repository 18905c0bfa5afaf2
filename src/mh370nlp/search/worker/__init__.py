"""The worker side (above :mod:`mh370nlp.search.engine`): the inputs by content and the setup id
(:mod:`.fingerprint`), the problem as a search solves it (:mod:`.problem`), what a worker keeps between tasks
(:mod:`.cache`) and the records its NLP tasks make (:mod:`.records`)."""
