"""The solver conformance suite, for the built-in solvers and for plug-ins alike.

As scikit-learn's ``check_estimator``: :func:`check_solver` runs one solver through the contract
every solver keeps, and raises :class:`AssertionError` with a message naming the solver, the
check and the instance at the first breach. It needs no pytest::

    from mrta_opt.testing import check_solver
    check_solver("my_solver.py:MySolver")               # a file, a registered name,
    check_solver(MySolver, fast_options={"restarts": 5})  # or a factory (class or callable)

The contract, one function per check (:data:`CHECKS`):

* ``valid``: without a time limit the solver stops by itself and returns a solution that passes
  the validator (:func:`mrta_opt.solvers.finalize`) on each instance: every site served once,
  one route per robot within its budget, every robot used unless idle robots are allowed, the
  status consistent with it (``OPTIMAL``, ``FEASIBLE`` or ``TIME_LIMIT``), the solver's ``name``
  and the seed recorded.
* ``seed``: the same seed gives the same solution and status, when the solver promises it
  (``deterministic_with_seed``, default ``True``); otherwise both runs are only checked valid.
* ``time_limit``: a time limit of 0.5 s is honoured within ``0.5 * 1.1 + 2`` seconds (the
  solve's own clock and the wall time around it) on the largest instance, with default options.
* ``unknown_option``: an unknown option is a :class:`~mrta_opt.errors.SolverError` when the
  solver is made as the registry makes it (:func:`mrta_opt.solvers.registry.build`).
* ``no_solution``: on an instance with a site beyond every budget, no solution, status
  ``INFEASIBLE`` or ``NO_SOLUTION``, and a message saying why.

The instances are built in code (:func:`small_instance`, :func:`paper_instance`,
:func:`infeasible_instance`), never read from files.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .errors import InternalError, SolverError, ValidationError
from .instance import Instance
from .result import Result, Status
from .solvers import registry
from .solvers.base import Solver

#: The time limit the ``time_limit`` check sets, and its allowance: ``limit * 1.1 + 2`` s.
TIME_LIMIT_S = 0.5


def time_allowance(limit: float) -> float:
    """Seconds a solve with time limit ``limit`` may take: 10% plus 2 s for start and stop."""
    return limit * 1.1 + 2.0


def euclidean_instance(coords: np.ndarray, **kw: Any) -> Instance:
    """An unrounded Euclidean instance (EXACT_2D) on ``coords``; the first point is the depot."""
    c = np.asarray(coords, dtype=float)
    cost = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1))
    return Instance(cost=cost, coords=c, edge_weight_type="EXACT_2D", **kw)


def _uniform(n_sites: int, seed: int, **kw: Any) -> Instance:
    rng = np.random.default_rng(seed)
    return euclidean_instance(np.vstack([[0.0, 0.0], rng.uniform(0, 100, (n_sites, 2))]), **kw)


def small_instance() -> Instance:
    """12 sites uniform in [0, 100]², 3 robots, budget 300: binding (the unbudgeted optimum
    needs a route of 346), small enough for exact solvers."""
    return _uniform(12, 0, n_robots=3, budgets=300, name="small-12x3")


def paper_instance() -> Instance:
    """``paper-s0``: the paper's scenario, 49 sites in [0, 100]², 4 robots, budget 500, the
    same points as ``instances/paper-s0.vrp`` (``mrta-opt generate --seed 0``)."""
    return _uniform(49, 0, n_robots=4, budgets=500.0, name="paper-s0")


def infeasible_instance() -> Instance:
    """10 sites, 2 robots, budget 50: some site is farther than 25 from the depot."""
    return _uniform(10, 0, n_robots=2, budgets=50, name="infeasible-10x2")


def default_instances() -> list[Instance]:
    """What :func:`check_solver` solves by default: :func:`small_instance` and
    :func:`paper_instance`."""
    return [small_instance(), paper_instance()]


SolverSpec = str | Callable[..., Solver]


class _Subject:
    """The solver under test: how to make it and what to call it in messages."""

    def __init__(self, solver: SolverSpec, options: Mapping[str, Any] | None):
        if isinstance(solver, str):
            self.factory, self.label = registry.get(solver), solver
        elif callable(solver):
            self.factory, self.label = solver, getattr(solver, "__name__", repr(solver))
        else:
            raise TypeError(
                "check_solver: expected a solver name, FILE.py:ATTRIBUTE or a factory "
                f"(class or callable), got {type(solver).__name__}"
            )
        self.registered = isinstance(solver, str) and solver in registry.available()
        self.options = dict(options or {})

    def make(self, **more: Any) -> Solver:
        return registry.build(self.factory, self.label, **{**self.options, **more})

    def solve(
        self, instance: Instance, *, options: Mapping[str, Any] | None = None, **kw
    ) -> Result:
        solver = self.make(**(options or {}))
        try:
            result = registry.run(instance, solver, bound=None, **kw)
        except (ValidationError, InternalError) as exc:
            raise AssertionError(f"{self.label} on {instance.name}: {exc}") from exc
        _require(
            isinstance(result, Result),
            f"{self.label} on {instance.name}: solve returned a {type(result).__name__}, "
            "not a Result",
        )
        _require(
            result.solver == solver.name,
            f"{self.label} on {instance.name}: Result.solver is {result.solver!r}, "
            f"the solver's name is {solver.name!r}",
        )
        return result

    def deterministic(self) -> bool:
        return bool(getattr(self.factory, "deterministic_with_seed", True))


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise AssertionError(message)


def check_result(instance: Instance, result: Result, label: str = "solver") -> None:
    """The checks every result passes: status consistent with the solution, a message when
    there is none, and a solution that serves every site once within the budgets."""
    where = f"{label} on {instance.name}"
    _require(isinstance(result.status, Status), f"{where}: status {result.status!r} is no Status")
    if result.solution is None:
        _require(
            result.status in (Status.INFEASIBLE, Status.NO_SOLUTION, Status.TIME_LIMIT),
            f"{where}: status {result.status} without a solution",
        )
        _require(bool(result.message), f"{where}: a result without a solution must say why")
        return
    _require(
        result.status in (Status.OPTIMAL, Status.FEASIBLE, Status.TIME_LIMIT),
        f"{where}: status {result.status} with a solution",
    )
    routes = result.solution.routes
    _require(
        len(routes) == instance.n_robots,
        f"{where}: {len(routes)} routes for {instance.n_robots} robots",
    )
    served = sorted(v for r in routes for v in r)
    ids = sorted(instance.node_ids[int(s)] for s in instance.sites)
    _require(served == ids, f"{where}: the routes do not serve every site exactly once")
    if not instance.allow_idle:
        _require(all(routes), f"{where}: a robot is idle but idle robots are not allowed")
    for k, r in enumerate(routes):
        length = instance.route_length([instance.index_of(v) for v in r])
        _require(
            instance.fits(length, k),
            f"{where}: robot {k}'s route length {length:.6g} exceeds its budget "
            f"{instance.budgets[k]:.6g}",
        )
    _require(
        result.metrics is not None
        and abs(result.metrics.total_cost - result.total_cost)
        <= 1e-6 * max(1.0, result.total_cost),
        f"{where}: metrics missing or disagreeing with the solution's cost",
    )


def check_valid(
    subject: _Subject, instances: Sequence[Instance], fast_options: Mapping[str, Any]
) -> None:
    for inst in instances:
        res = subject.solve(inst, options=fast_options, seed=1)
        check_result(inst, res, subject.label)
        _require(res.seed == 1, f"{subject.label} on {inst.name}: seed 1 recorded as {res.seed}")
        _require(
            res.solution is not None,
            f"{subject.label} found no solution on {inst.name} ({res.status}): {res.message}",
        )


def check_seed(
    subject: _Subject, instances: Sequence[Instance], fast_options: Mapping[str, Any]
) -> None:
    inst = instances[0]  # no time limit: the solver's own rule stops it
    a = subject.solve(inst, options=fast_options, seed=3)
    b = subject.solve(inst, options=fast_options, seed=3)
    check_result(inst, a, subject.label)
    check_result(inst, b, subject.label)
    if subject.deterministic():
        _require(
            a.solution == b.solution and a.status is b.status,
            f"{subject.label} on {inst.name}: seed 3 gave two different answers "
            f"({a.status} {a.total_cost}, {b.status} {b.total_cost}); set "
            "deterministic_with_seed = False if the answer depends on timing",
        )


def check_time_limit(
    subject: _Subject, instances: Sequence[Instance], fast_options: Mapping[str, Any]
) -> None:
    inst = max(instances, key=lambda i: i.n_sites)
    allowed = time_allowance(TIME_LIMIT_S)
    t = time.perf_counter()
    res = subject.solve(
        inst, seed=0, time_limit=TIME_LIMIT_S
    )  # default options: the clock stops it
    wall = time.perf_counter() - t
    check_result(inst, res, subject.label)
    for what, seconds in (("runtime_s", res.runtime_s), ("wall time", wall)):
        _require(
            seconds <= allowed,
            f"{subject.label} on {inst.name}: {what} {seconds:.2f} s on a time limit of "
            f"{TIME_LIMIT_S} s (allowed {allowed:.2f} s)",
        )


def check_unknown_option(
    subject: _Subject, instances: Sequence[Instance], fast_options: Mapping[str, Any]
) -> None:
    try:
        subject.make(no_such_option=1)
    except SolverError as exc:
        _require(
            "no_such_option" in str(exc),
            f"{subject.label}: the error for an unknown option does not name it: {exc}",
        )
    else:
        raise AssertionError(f"{subject.label}: unknown option no_such_option=1 was accepted")


def check_no_solution(
    subject: _Subject, instances: Sequence[Instance], fast_options: Mapping[str, Any]
) -> None:
    inst = infeasible_instance()
    res = subject.solve(inst, options=fast_options, seed=0)
    check_result(inst, res, subject.label)
    _require(
        res.solution is None and res.status in (Status.INFEASIBLE, Status.NO_SOLUTION),
        f"{subject.label} on {inst.name}: expected no solution (INFEASIBLE or NO_SOLUTION), "
        f"got {res.status}",
    )


Check = Callable[[_Subject, Sequence[Instance], Mapping[str, Any]], None]

#: The checks by name, in the order :func:`check_solver` runs them.
CHECKS: dict[str, Check] = {
    "valid": check_valid,
    "seed": check_seed,
    "time_limit": check_time_limit,
    "unknown_option": check_unknown_option,
    "no_solution": check_no_solution,
}


def check_solver(
    solver: SolverSpec,
    instances: Iterable[Instance] | None = None,
    fast_options: Mapping[str, Any] | None = None,
    *,
    options: Mapping[str, Any] | None = None,
    checks: Iterable[str] | None = None,
) -> None:
    """Run ``solver`` through the conformance checks; an :class:`AssertionError` names a breach.

    Parameters
    ----------
    solver
        A registered name, ``"FILE.py:ATTRIBUTE"``, or a factory (a class or callable whose
        keywords are the options) making an object with ``name`` and ``solve``.
    instances
        Feasible instances the solver must solve without a time limit, smallest first (the
        seed check uses the first, the time-limit check the largest). Default
        :func:`default_instances`.
    fast_options
        Options for the runs without a time limit, to keep them quick while the solver stops
        by its own rule (e.g. fewer iterations). The time-limit check uses the defaults.
    options
        Options for every run (e.g. a required one).
    checks
        Names from :data:`CHECKS` to run, default all.
    """
    subject = _Subject(solver, options)
    chosen = list(CHECKS) if checks is None else list(checks)
    unknown = sorted(set(chosen) - set(CHECKS))
    if unknown:
        raise ValueError(f"checks: unknown {', '.join(unknown)}; known: {', '.join(CHECKS)}")
    insts = default_instances() if instances is None else list(instances)
    if not insts:
        raise ValueError("instances: need at least one instance")
    if subject.registered:
        _require(
            bool(registry.available()[solver]),  # type: ignore[index]
            f"{subject.label}: registered without a description (a docstring or `description`)",
        )
    for name in chosen:
        CHECKS[name](subject, insts, dict(fast_options or {}))
