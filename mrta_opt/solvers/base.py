"""The solver contract: one :class:`Solver` protocol, a base class, and the run wrapper.

A solver is any object with ``name`` and ``solve(instance, *, seed, time_limit, progress) ->
Result``. Options are constructor keywords (scikit-learn style): constructors only store them.
Whatever a solver returns passes :func:`finalize` (the independent validator and the metrics)
before anyone sees it. :class:`BaseSolver` loads heavy code in :meth:`BaseSolver.prepare` before
its clock starts.
"""

from __future__ import annotations

import dataclasses
import math
import time
import weakref
from collections.abc import Callable
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ..errors import InternalError, SolverError
from ..instance import Instance
from ..metrics import evaluate
from ..objective import FEATURES, NO_MATRIX, Objective
from ..result import Result, Status
from ..solution import validate
from .common import check_seed, check_time_limit  # noqa: F401  (re-exported)

#: Called during a search with a dict such as ``{"time": 0.1, "best_cost": 812.3}``.
Progress = Callable[[dict[str, Any]], None]


@runtime_checkable
class Solver(Protocol):
    """What the registry holds: a named object that solves instances."""

    name: str

    def solve(
        self,
        instance: Instance,
        *,
        seed: int = 0,
        time_limit: float | None = None,
        progress: Progress | None = None,
    ) -> Result: ...


@dataclasses.dataclass
class Context:
    """Per-solve state handed to :meth:`BaseSolver._solve`: seed, clock and progress hook.

    ``history`` keeps every reported change of ``best_cost`` or ``bound`` with its time, for
    whoever listens or not; :meth:`BaseSolver.solve` puts it in ``Result.trace["progress"]``
    (what trace plots draw, the same for every solver).
    """

    seed: int = 0
    time_limit: float | None = None
    progress: Progress | None = None
    start: float = dataclasses.field(default_factory=time.perf_counter)
    history: list[dict[str, float]] = dataclasses.field(default_factory=list)

    @property
    def rng(self) -> np.random.Generator:
        return np.random.default_rng(self.seed)

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def time_left(self) -> float:
        return math.inf if self.time_limit is None else self.time_limit - self.elapsed()

    def expired(self) -> bool:
        return self.time_left() <= 0

    def report(self, **info: Any) -> None:
        event = {"time": self.elapsed(), **info}
        kept = {k: float(event[k]) for k in ("best_cost", "bound") if event.get(k) is not None}
        last = self.history[-1] if self.history else {}
        if kept and any(last.get(k) != v for k, v in kept.items()):
            self.history.append({**last, **kept, "time": event["time"]})
        if self.progress is not None:
            self.progress(event)


class BaseSolver:
    """Base for the built-in solvers: checks the inputs, times the solve, validates the output.

    Subclasses are dataclasses whose fields are their options, and implement ``_solve``.

    ``deterministic_with_seed`` promises that the same seed and options give the same solution
    whenever the solve ends by the solver's own stopping rule (iterations, stall, convergence)
    rather than by the clock; a solver whose answer depends on timing (a peer library's
    time-bounded search) sets it to ``False``. The conformance suite holds every solver to it.

    ``honours_time_limit`` promises that a solve returns within its ``time_limit`` (give or
    take the final validation); every built-in solver keeps it
    (``benchmarks/bench_time_limits.py``), and ``mrta-opt solve --time-limit`` warns once for
    a solver that sets it to ``False``. ``uses_every_robot`` says that the solver gives every
    robot a route whenever it can, whether or not ``instance.allow_idle`` would let it leave
    one at the depot (``--allow-idle`` then changes nothing, and the command line says so).

    ``capabilities`` declares what the solver honours: objectives by name (``"sum"``,
    ``"makespan"``) and the features ``"robot-costs"`` (a cost matrix or speed per robot) and
    ``"task-types"`` (robots that may serve only the sites whose sensors they carry). A solve of
    an instance whose :attr:`~mrta_opt.Instance.requirements` it lacks is refused with one
    line (:func:`check_capabilities`), before anything runs; the conformance suite runs every
    solver on every combination it declares. A solver object without the attribute (a plug-in)
    is taken to support min-sum on identical robots only.

    Infeasibility is judged here too, for every solver: :func:`infeasibility_proof` before
    ``_solve`` (a site out of reach, too many robots, service times beyond the budgets), and
    after a ``_solve`` that found no plan, the budgets against the Held-Karp and LP bounds of
    the routes (:func:`mrta_opt.bounds.budget_shortfall`), so that "none found" becomes
    ``INFEASIBLE`` wherever a proof is at hand.
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    deterministic_with_seed: ClassVar[bool] = True
    honours_time_limit: ClassVar[bool] = True
    uses_every_robot: ClassVar[bool] = False
    capabilities: ClassVar[frozenset[str]] = frozenset({"sum"})

    def solve(
        self,
        instance: Instance,
        *,
        seed: int = 0,
        time_limit: float | None = None,
        progress: Progress | None = None,
    ) -> Result:
        seed, time_limit = check_seed(seed), check_time_limit(time_limit)
        check_capabilities(self, instance)
        # the checks that need no search come before loading code (an instance they refuse
        # loads none), and their seconds count against the clock
        checking = time.perf_counter()
        proof = infeasibility_proof(instance)
        check_s = time.perf_counter() - checking
        load_s = 0.0
        if proof:
            result = Result(None, Status.INFEASIBLE, message=proof)
            result.runtime_s = check_s
        else:
            loading = time.perf_counter()
            self.prepare_for(instance)  # before the clock starts: loading code is not searching
            load_s = time.perf_counter() - loading
            ctx = Context(
                seed=seed,
                time_limit=time_limit,
                progress=progress,
                start=time.perf_counter() - check_s,
            )
            result = self._solve(instance, ctx)
            if result.solution is None and result.status != Status.INFEASIBLE:
                result = _proven_infeasible(instance, result, ctx)
            result.runtime_s = ctx.elapsed()
            if ctx.history:
                result.trace.setdefault("progress", ctx.history)
        result.load_s = load_s
        result.solver, result.seed = self.name, seed
        return finalize(instance, result)

    def prepare(self) -> None:
        """Load what a solve needs (heavy imports, compiled kernels) before the clock starts.

        :meth:`solve` calls it once the instance has passed the checks that need no search
        (:func:`infeasibility_proof`: an instance refused there loads nothing, and a solver's
        own checks made here, such as an installed backend, do not run for it), and reports
        the seconds it took as ``Result.load_s``, not as ``runtime_s`` and not against the
        time limit: in a fresh process a 0.1 s search must not lose its time to loading code.
        It runs at every solve, so it must cost nothing once done (each loader remembers it
        has run). The base class loads nothing.
        """

    def prepare_for(self, instance: Instance) -> None:
        """:meth:`prepare`, plus what only some instances need (a kernel for large ones); the
        same rules (before the clock, free once done). The base class calls :meth:`prepare`."""
        self.prepare()

    def _solve(self, instance: Instance, ctx: Context) -> Result:
        raise NotImplementedError

    def options(self) -> dict[str, Any]:
        return dataclasses.asdict(self) if dataclasses.is_dataclass(self) else {}


def capabilities_of(solver: Any) -> frozenset[str]:
    """What ``solver`` declares it supports (see :attr:`BaseSolver.capabilities`)."""
    return frozenset(getattr(solver, "capabilities", None) or {Objective.SUM.value})


def missing_capabilities(solver: Any, instance: Instance) -> list[str]:
    """What ``instance`` requires that ``solver`` does not declare, objective first."""
    have = capabilities_of(solver)
    return [
        need
        for need in (instance.objective.value, *FEATURES, NO_MATRIX)
        if need in instance.requirements and need not in have
    ]


def check_capabilities(solver: Any, instance: Instance) -> None:
    """Refuse, in one :class:`SolverError` line, an instance ``solver`` cannot honour."""
    missing = missing_capabilities(solver, instance)
    if not missing:
        return
    words = {
        "sum": "the min-sum objective",
        "makespan": "the makespan (min-max) objective",
        "robot-costs": "robot-specific costs",
        "task-types": "task types and robot sensors",
        NO_MATRIX: "instances without a cost matrix",
    }
    name = getattr(solver, "name", type(solver).__name__)
    able = _able_solvers(instance)
    raise SolverError(
        f"solver {name}: does not support {' or '.join(words.get(m, m) for m in missing)}, "
        f"which {instance.name} has" + (f"; solvers that do: {', '.join(able)}" if able else "")
    )


def _able_solvers(instance: Instance) -> list[str]:
    from .registry import factories

    out = []
    for name, factory in factories().items():
        if instance.requirements <= capabilities_of(factory):
            out.append(name)
    return out


def _proven_infeasible(instance: Instance, result: Result, ctx: Context) -> Result:
    """``result`` (no plan found) as :attr:`Status.INFEASIBLE` where the budgets together are
    shown too short (:func:`~mrta_opt.bounds.budget_shortfall`, within the time left), the
    proof as its message; else ``result`` as it is."""
    from ..bounds import budget_shortfall

    left = None if ctx.time_limit is None else ctx.time_left()
    proof = budget_shortfall(instance, time_limit=left)
    if not proof:
        return result
    result.status = Status.INFEASIBLE
    result.message = proof
    return result


def infeasibility_proof(instance: Instance) -> str:
    """A reason the instance has no solution that needs no search, or ``""``."""
    far = instance.unreachable_sites()
    if far.size:
        ids = [instance.node_ids[i] for i in far[:5]]
        if instance.has_task_types or instance.robot_specific:
            return (
                f"budget: {far.size} site(s) (e.g. {', '.join(map(str, ids))}) are farther than "
                "the budget of every robot that may serve them allows for a trip from the "
                "depot and back, even through other sites"
            )
        return (
            f"budget: {far.size} site(s) (e.g. {', '.join(map(str, ids))}) are farther than any "
            f"robot's budget {instance.budgets.max():.6g} allows for a trip from the depot and "
            "back, even through other sites"
        )
    service = float(instance.service_times[instance.sites].sum())
    if float(instance.budget_limits.sum()) < service:  # routes are at least their service
        return (
            f"budget: the robots' budgets add up to {float(instance.budgets.sum()):.6g}, less "
            f"than the {service:.6g} of service time the sites need in all"
        )
    if not instance.allow_idle and instance.n_robots > instance.n_sites:
        return (
            f"robots: {instance.n_robots} robots cannot each serve a site of {instance.n_sites};"
            " allow idle robots or use fewer"
        )
    if not instance.allow_idle and (instance.has_task_types or instance.robot_specific):
        fits = instance.robot_trip_fits()
        idle = np.flatnonzero(~fits.any(axis=1))
        if idle.size:
            k = int(idle[0])
            why = (
                f"carries sensors {', '.join(sorted(instance.robot_sensors[k])) or 'none'}"
                if instance.has_task_types
                else "has its budget"
            )
            return (
                f"robots: robot {k} {why} and can serve no site within its budget, but every "
                "robot must be used; allow idle robots"
            )
        if not _has_matching(fits):
            return (
                "robots: the sites each robot may serve leave some robot without a site of its "
                "own, but every robot must be used; allow idle robots"
            )
    return ""


def _has_matching(fits: np.ndarray) -> bool:
    """Whether every robot can get a distinct site it may serve (a bipartite matching)."""
    from scipy.optimize import linear_sum_assignment

    m = fits.shape[0]
    if m > fits.shape[1]:
        return False
    rows, cols = linear_sum_assignment(np.where(fits, 0.0, 1.0))
    return bool(fits[rows, cols].all()) and len(rows) == m


def routes_over_budget(instance: Instance, routes: list[list[int]]) -> list[int]:
    """Robots whose route (matrix indices) is longer than their budget."""
    return [k for k, r in enumerate(routes) if not instance.fits(instance.route_length(r, k), k)]


def finalize(instance: Instance, result: Result) -> Result:
    """Validate ``result.solution`` against ``instance`` and attach its metrics.

    Done once per solution: a result already finalized on this instance with this very solution
    object (solutions are immutable) keeps its metrics, and only the bound is checked again, so
    ``mrta_opt.solve`` after a solver's own :meth:`BaseSolver.solve` validates once. A changed
    solution (``uncross``) or another instance is validated afresh.

    Raises :class:`~mrta_opt.errors.ValidationError` if the solution is wrong: a solver bug.
    """
    if result.solution is not None:
        checked = result._checked
        if not (
            checked is not None
            and checked[0]() is instance
            and checked[1] is result.solution
            and result.metrics is not None
        ):
            validate(instance, result.solution)
            result.metrics = evaluate(instance, result.solution)
            result._checked = (weakref.ref(instance), result.solution)
        value = result.metrics.objective_value
        if result.lower_bound is not None and result.lower_bound > value * (1 + 1e-6) + 1e-6:
            raise InternalError(
                f"{result.solver}: lower bound {result.lower_bound} exceeds the "
                f"{instance.objective.value} {value} of its validated solution on {instance.name}"
            )
    elif result.status in (Status.OPTIMAL, Status.FEASIBLE):
        raise AssertionError(f"{result.solver}: status {result.status} without a solution")
    return result
