"""What a solver returns: a validated solution with status, runtime, bound and search trace."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from .metrics import Metrics
from .metrics import gap as relative_gap
from .solution import Solution


class Status(enum.StrEnum):
    """Outcome of a solve.

    ``OPTIMAL``: proven optimal. ``FEASIBLE``: a valid solution, not proven optimal.
    ``TIME_LIMIT``: the time limit stopped the search; the incumbent, if any, is returned.
    ``INFEASIBLE``: proven that no solution meets the budgets. ``NO_SOLUTION``: the solver found
    no solution and proved nothing (a heuristic that failed; ``message`` says why).
    """

    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    TIME_LIMIT = "time_limit"
    INFEASIBLE = "infeasible"
    NO_SOLUTION = "no_solution"


@dataclass
class Result:
    """A solver's answer.

    Attributes
    ----------
    solution
        The validated solution, or ``None`` when there is none.
    status
        See :class:`Status`.
    runtime_s
        Wall-clock seconds of the solve, validation excluded; what the time limit bounds.
    lower_bound
        A proven lower bound on the optimal objective value (the total cost for ``sum``, the
        longest route for ``makespan``), when known.
    solver, seed
        Which solver made it, with which seed.
    metrics
        Figures recomputed from the instance (see :func:`mrta_opt.metrics.evaluate`).
    trace
        The search history for plots: named series, e.g. ``{"best_cost": [...]}``.
    message
        Why there is no solution, or what limited it (e.g. a budget that blocked a move).
    load_s
        Wall-clock seconds spent loading the solver's code before the solve's clock started
        (imports, compiled kernels; :meth:`mrta_opt.solvers.BaseSolver.prepare`): large in
        a fresh process, about zero once loaded. Not part of ``runtime_s``.
    """

    solution: Solution | None
    status: Status
    runtime_s: float = 0.0
    lower_bound: float | None = None
    solver: str = ""
    seed: int | None = None
    metrics: Metrics | None = None
    trace: dict[str, list] = field(default_factory=dict)
    message: str = ""
    load_s: float = 0.0
    #: Which (instance, solution) :func:`mrta_opt.solvers.finalize` validated and measured:
    #: a second call on the same pair (``mrta_opt.solve`` after the solver's own) does it once.
    _checked: tuple | None = field(default=None, repr=False, compare=False)

    def __getstate__(self) -> dict:
        # what finalize checked refers to an instance in this process (a weak reference, which
        # does not pickle): a copy elsewhere is validated again when it is finalized there
        return {**self.__dict__, "_checked": None}

    @property
    def total_cost(self) -> float | None:
        return None if self.solution is None else self.solution.total_cost

    @property
    def objective_value(self) -> float | None:
        """The solution's value under its instance's objective (from the metrics: the total
        cost for ``sum``, the longest route for ``makespan``)."""
        if self.solution is None:
            return None
        if self.metrics is None:
            return self.solution.total_cost
        return self.metrics.objective_value

    @property
    def route_costs(self) -> tuple[float, ...] | None:
        return None if self.solution is None else self.solution.route_costs

    @property
    def gap(self) -> float | None:
        """The MIP solver's relative gap, ``(value - lower_bound) / value``, against this
        run's own :attr:`lower_bound`; ``None`` without both. It bounds how far the solution
        can be from the optimum; the distance to a *known* optimum or best-known value is
        :func:`mrta_opt.metrics.excess` instead."""
        if self.solution is None or self.lower_bound is None:
            return None
        return relative_gap(self.objective_value, self.lower_bound)

    @property
    def has_solution(self) -> bool:
        return self.solution is not None

    def summary(self, instance=None) -> str:
        """A short human summary, a few lines; sites by their file ids when ``instance`` is
        given (else by matrix index)."""
        if self.solution is not None:
            routes = (
                [list(r) for r in self.solution.routes]
                if instance is None
                else self.solution.node_id_routes(instance)
            )
        lines = [
            f"solver {self.solver}  status {self.status.value}  time {self.runtime_s:.3f} s"
            f" (after {self.load_s:.3f} s loading code)"
        ]
        if self.solution is not None and self.metrics is not None:
            mt = self.metrics
            bound = "-" if self.lower_bound is None else f"{self.lower_bound:.6g}"
            gap = "-" if self.gap is None else f"{100 * self.gap:.2f}%"
            if mt.objective == "sum":  # the bound and gap follow the objective's value
                figures = f"total cost {mt.total_cost:.6g}  bound {bound}  gap {gap}  makespan "
                figures += f"{mt.makespan:.6g}"
            else:
                figures = f"{mt.objective} {mt.objective_value:.6g}  bound {bound}  gap {gap}  "
                figures += f"total cost {mt.total_cost:.6g}"
            lines.append(
                f"{figures}  load balance {mt.load_balance:.4g}  crossings "
                f"{'-' if mt.crossings is None else mt.crossings}"
            )
            for k, (route, cost) in enumerate(zip(routes, mt.route_costs, strict=True)):
                head = " ".join(map(str, route[:12])) + (" ..." if len(route) > 12 else "")
                sites = f"{len(route)} site{'' if len(route) == 1 else 's'}"
                lines.append(f"  robot {k}: {sites}, cost {cost:.6g}: {head}")
        if self.message:
            lines.append(self.message)
        return "\n".join(lines)
