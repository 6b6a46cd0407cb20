"""The objective: what a plan's route costs are worth, asked by every layer.

The validator, the metrics, the local-search moves, the split, the exact models and the bounds
ask the instance's :class:`Objective` for a plan's value instead of summing route costs
themselves (as every PyVRP operator asks its ``CostEvaluator``). Two objectives:

``sum``
    Eq. 1 of the paper: the sum of the route costs (min-sum; the default).
``makespan``
    The longest route's cost (min-max); of two plans with the same longest route, the one with
    the smaller total is better (:meth:`Objective.key`).

A route's cost is robot ``k``'s own travel cost ``sum c(i, j, k)`` over its arcs
(:meth:`mrta_opt.Instance.route_cost`); service times count against budgets, not cost.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable

from .errors import InstanceError


class Objective(enum.StrEnum):
    """The objective of an instance; its value is the string used in files, CLI and JSON."""

    SUM = "sum"
    MAKESPAN = "makespan"

    @classmethod
    def parse(cls, value: object, where: str = "objective") -> Objective:
        """The objective named ``value`` (an :class:`Objective` or its name), else an
        :class:`~mrta_opt.errors.InstanceError` that names ``where``."""
        if isinstance(value, Objective):
            return value
        try:
            return cls(str(value).strip().lower())
        except ValueError:
            names = ", ".join(o.value for o in cls)
            raise InstanceError(f"{where}: unknown objective {value!r}; choose {names}") from None

    def evaluate(self, route_costs: Iterable[float]) -> float:
        """The plan's objective value from its route costs (``0`` for no routes)."""
        costs = [float(c) for c in route_costs]
        if self is Objective.SUM:
            return math.fsum(costs)
        return max(costs, default=0.0)

    def key(self, route_costs: Iterable[float]) -> tuple[float, float]:
        """What plans are ranked by, smallest best: ``(value, total cost)``, so ties of the
        longest route are broken by the total."""
        costs = [float(c) for c in route_costs]
        return self.evaluate(costs), math.fsum(costs)

    def combine(self, a: float, b: float) -> float:
        """The value of two groups of routes together: ``a + b`` (sum) or ``max(a, b)``."""
        return a + b if self is Objective.SUM else max(a, b)

    @property
    def description(self) -> str:
        if self is Objective.SUM:
            return "sum of the route costs (Eq. 1)"
        return "cost of the longest route, ties broken by the total"


#: The capability names a solver declares (:attr:`mrta_opt.solvers.BaseSolver.capabilities`)
#: and an instance requires (:attr:`mrta_opt.Instance.requirements`), besides its objective.
ROBOT_COSTS = "robot-costs"
TASK_TYPES = "task-types"
FEATURES = (ROBOT_COSTS, TASK_TYPES)
#: Solving an instance that holds no cost matrix (:class:`mrta_opt.points.PointInstance`); not
#: one of the :data:`FEATURES` the conformance suite combines (its instances have matrices).
NO_MATRIX = "no-matrix"
