"""The pipeline's words: the task functions a task runs (:class:`TaskKind`, a task's ``kind``), the stages a
task's record belongs to (:class:`Stage`, its ``stage``), and the order in which waiting tasks run."""

from __future__ import annotations

from enum import StrEnum


class TaskKind(StrEnum):
    """The task function a task runs (:func:`mh370nlp.search.pipeline.solves.run_task` dispatches on it)."""

    EVALUATE = "evaluate"  # a batch of trajectories with the screen's integrator
    EXACT = "exact"  # a batch of trajectories with the NLP's own integrator
    SOLVE = "solve"  # IPOPT from a start
    DOCUMENT = "document"  # the solution document of a solve's optimum
    PREPARE = "prepare"  # build a worker's NLP before it is needed


class Stage(StrEnum):
    """The stage a task's record belongs to: the coordinator routes a finished task to the collaborator that
    owns its stage (:class:`mh370nlp.search.pipeline.flow.Flow`)."""

    SCREEN = "screen"
    REGION = "region"
    EXACT = "exact"
    DENSITY = "density"
    POLISH = "polish"
    PROFILE = "profile"
    DOCUMENT = "document"
    PREPARE = "prepare"


EVALUATIONS = (Stage.SCREEN, Stage.REGION, Stage.EXACT, Stage.DENSITY)  # batches of trajectories
SOLVES = (Stage.POLISH, Stage.PROFILE)  # NLP solves

# the order in which waiting tasks run: the chain of solves first (it is the longest path), then the chain of
# evaluations (region waves -> verification -> density rounds), then the documents, which nothing waits on
PRIORITY = {
    Stage.PREPARE: 0,
    Stage.POLISH: 0,
    Stage.PROFILE: 0,
    Stage.SCREEN: 1,
    Stage.REGION: 2,
    Stage.EXACT: 2,
    Stage.DENSITY: 2,
    Stage.DOCUMENT: 3,
}
