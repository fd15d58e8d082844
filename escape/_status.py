"""The one status vocabulary of the package's result objects.

``Status`` is a ``str``-valued enum (``enum.StrEnum``): a member *is* its text, so it compares
equal to the strings that archives, stored analyses, caches and ``--json`` output held before
it existed (``Status.COMPLETE == "complete"``), is written as that text (HDF5 attributes, JSON,
f-strings), and ``Status(text)`` reads such a text back.

Who uses which members:

- ``SimulationResult.status`` (``escape.result``; set by the stopping rule, ``escape._stopping``):
  ``COMPLETE`` (event target and start-up rule met), ``BUDGET`` (step budget spent first),
  ``INTERRUPTED`` (Ctrl-C; the partial run of ``SimulationInterrupted``).
- ``CorrectedFit.status`` (``escape.analysis``): ``OK``, or ``NO_ACCEPTABLE_MODEL`` (no model of
  ``log Z`` has a chi-square p-value of at least ``escape.fit.P_ACCEPT``).
- ``TheoryAction.status`` (``escape.analysis``): the solver's outcome as the text of its code in
  ``escape.wkb.MESSAGES`` (``"0"``: a connection, ``"1"``: none, ...; ``Status.of_action``),
  ``CONTINUED`` where continuation along the scan found the connection, or ``ERROR`` where the
  solver raised (the exception in ``TheoryAction.detail``).

``escape.wkb.ActionResult`` keeps its integer code and message table (``wkb.MESSAGES``), as
``scipy.integrate.solve_bvp`` has its own; ``of_action`` is the one map from it.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = ["Status"]


class Status(StrEnum):
    """Status of a result object (module docstring: which object uses which member)."""

    # a simulation run
    COMPLETE = "complete"
    BUDGET = "budget"
    INTERRUPTED = "interrupted"
    # a finite-barrier fit (the p-value is escape.fit.P_ACCEPT's, checked there)
    OK = "ok"
    NO_ACCEPTABLE_MODEL = "no model with p >= 0.01"
    # a WKB action: the codes of escape.wkb.MESSAGES, as text, then continuation and an exception
    CONNECTION = "0"
    NO_CONNECTION = "1"
    BVP_FAILED = "2"
    CHECKS_FAILED = "3"
    SHOOT_FAILED = "4"
    GMAM_FAILED = "5"
    POLE = "6"
    CONTINUED = "continued"
    ERROR = "error"

    @classmethod
    def of_action(cls, code) -> Status:
        """The member of an ``escape.wkb.ActionResult.status`` code (0..6)."""
        return cls(str(int(code)))
