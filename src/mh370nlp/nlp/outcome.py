"""The outcome of one run of the NLP, as a fact and not as text: what IPOPT returned, compared by equality with
IPOPT's documented return-status names, or what a check after it found (the weather check's own flag).

Every reader (a sweep's record, the pipeline's FL walk, ``mh370nlp solve``'s hint, the covariance) reads the
:class:`Outcome`; IPOPT's return status is kept, unchanged, beside it for the record.
"""

from __future__ import annotations

from ..results.model.solution import Outcome

# IPOPT's return statuses (ApplicationReturnStatus, as CasADi's ``stats()["return_status"]`` names them)
SOLVE_SUCCEEDED = "Solve_Succeeded"
SOLVED_TO_ACCEPTABLE_LEVEL = "Solved_To_Acceptable_Level"
INFEASIBLE_PROBLEM_DETECTED = "Infeasible_Problem_Detected"
RESTORATION_FAILED = "Restoration_Failed"
IPOPT_SUCCESS = (SOLVE_SUCCEEDED, SOLVED_TO_ACCEPTABLE_LEVEL)
__all__ = ["IPOPT_SUCCESS", "Outcome", "ipopt_outcome"]  # Outcome: the solution document's own enum


def ipopt_outcome(return_status: str, success: bool) -> Outcome:
    """The outcome of an IPOPT run from its return status and CasADi's success flag."""
    if success and return_status in IPOPT_SUCCESS:
        return Outcome.SOLVED
    if return_status == INFEASIBLE_PROBLEM_DETECTED:
        return Outcome.INFEASIBLE
    if return_status == RESTORATION_FAILED:
        return Outcome.RESTORATION_FAILED
    return Outcome.FAILED
