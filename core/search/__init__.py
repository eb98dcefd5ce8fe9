"""The search: the paper's best-first search over the joint lattice, to a goal point.

``lattice`` (the grid of step r), ``best_first`` (the search in general form), ``lattice_search``
(the same search with its open lists compiled), ``costs`` (equations (1)-(3)), ``heuristics``
(R1 and the obstacle-aware distance field), ``goal_set`` (where it aims), ``options`` (settings
and answer) and ``planner`` (:func:`plan_path`: restarts, goal snapping, the plan's end).

Exports :func:`plan_path`, :class:`PlannerOptions`, :class:`PlanResult`, :class:`PlanStatus`,
:class:`Heuristic` and :class:`Criterion`.
"""

from core.search.costs import Criterion
from core.search.options import Heuristic, PlannerOptions, PlanResult, PlanStatus
from core.search.planner import plan_path

__all__ = ["Criterion", "Heuristic", "PlanResult", "PlanStatus", "PlannerOptions", "plan_path"]
