"""The execution engine (the lowest room of :mod:`mh370nlp.search`): a stage of tasks with stable ids run on an
executor (:mod:`.driver`, :mod:`.executors`), streamed to an output folder that is the resume record
(:mod:`.store`), the statuses of the records (:mod:`.status`) and the wrapper every task function is written
with (:mod:`.tasks`).  It knows nothing of MH370: it imports no other room."""
