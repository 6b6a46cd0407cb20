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
* ``combinations``: every combination of an objective (``sum``, ``makespan``) with or without
  robot-specific costs and task types (:data:`COMBINATIONS`), read from the solver's
  ``capabilities`` when the check runs (:func:`check_combination`). One it declares: on small
  instances of that combination (:func:`combination_instances`) a valid solution (sensors,
  each robot's own costs and budget), its objective value and ``lower_bound <=`` that value,
  and the same answer for the same seed where the solver promises it. One it does not
  declare: refused with a one-line :class:`~mrta_opt.errors.SolverError` that names the
  feature.

Every result is also checked against the instance's data here, independently of the library's
validator (:func:`check_result`): the sites served once, each by a robot that carries its types,
each route within its robot's budget in the robot's own lengths, the costs, the objective value
and the bound.

The instances are built in code (:func:`small_instance`, :func:`paper_instance`,
:func:`infeasible_instance`, :func:`combination_instances`), never read from files.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from .errors import InternalError, SolverError, ValidationError
from .instance import Instance
from .objective import FEATURES, ROBOT_COSTS, TASK_TYPES, Objective
from .result import Result, Status
from .solvers import registry
from .solvers.base import Solver, capabilities_of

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


#: Every combination of requirements the ``combinations`` check goes through: each objective,
#: with and without robot-specific costs and task types.
COMBINATIONS: tuple[frozenset[str], ...] = tuple(
    frozenset({objective.value, *features})
    for objective in Objective
    for features in ((), (ROBOT_COSTS,), (TASK_TYPES,), (ROBOT_COSTS, TASK_TYPES))
)

#: What a refusal must say for each missing requirement (a regular expression, any case).
FEATURE_WORDS = {
    Objective.SUM.value: r"min-sum|\bsum\b",
    Objective.MAKESPAN.value: r"makespan|min-max",
    ROBOT_COSTS: r"robot-specific costs|robot-costs|robot costs",
    TASK_TYPES: r"task types|task-types|sensors",
}


def combination_name(combination: Iterable[str]) -> str:
    """``"makespan+robot-costs+task-types"``: the objective first, then the features."""
    combo = set(combination)
    order = [o.value for o in Objective] + list(FEATURES)
    return "+".join([c for c in order if c in combo] + sorted(combo - set(order)))


def combination_instances(combination: Iterable[str]) -> list[Instance]:
    """Small instances whose :attr:`~mrta_opt.Instance.requirements` are ``combination``.

    8 sites uniform in [0, 100]², 3 robots, every robot used. Robot-specific costs: one
    instance with a cost matrix per robot (the Euclidean costs times a symmetric factor per
    arc and robot in [0.7, 1.6]; robot 0 travels at the Euclidean costs), and one with robot
    speeds 1, 1.25 and 0.8 and idle robots allowed. Task types: sites need ``A``, ``B`` or
    both; robot 0 carries both, robot 1 ``A``, robot 2 ``B``. Budgets: robot 0 none; robots 1
    and 2 five percent above their farthest round trip to a site they may serve (in their own
    lengths), which binds (without types neither could serve every site), yet a plan exists
    (robot 0 can serve everything, and each of the others can reach a site of its own).
    """
    combo = frozenset(combination)
    objective = Objective.MAKESPAN if Objective.MAKESPAN.value in combo else Objective.SUM
    rng = np.random.default_rng(7)
    coords = np.vstack([[0.0, 0.0], rng.uniform(0, 100, (8, 2))])
    n, m = 9, 3
    name = f"combo-8x3-{combination_name(combo)}"
    base = euclidean_instance(coords, n_robots=m, objective=objective, name=name)
    fleets: list[dict[str, Any]] = [{}]
    if ROBOT_COSTS in combo:
        factors = rng.uniform(0.7, 1.6, (m, n, n))
        factors = (factors + factors.transpose(0, 2, 1)) / 2
        factors[0] = 1.0
        fleets = [
            {"robot_costs": base.cost[None] * factors},
            {"robot_speeds": [1.0, 1.25, 0.8], "allow_idle": True, "name": f"{name}-speeds"},
        ]
    types: dict[str, Any] = {}
    if TASK_TYPES in combo:
        a, b, ab = frozenset("A"), frozenset("B"), frozenset("AB")
        types = {
            "site_types": [frozenset(), a, a, b, b, ab, a, b, ab],
            "robot_sensors": [ab, a, b],
        }
    out = []
    for fleet in fleets:
        inst = base.replace(**fleet, **types)
        budgets = [np.inf]
        for k in range(1, m):
            length = inst.lengths_of(k)
            trips = [
                length[inst.depot, i] + length[i, inst.depot]
                for i in inst.sites
                if inst.may_serve(k, int(i))
            ]
            budgets.append(1.05 * max(trips))
        inst = inst.replace(budgets=budgets)
        if inst.requirements != combo:
            raise InternalError(
                f"combination_instances: {inst.name} requires {sorted(inst.requirements)}, "
                f"not {sorted(combo)}"
            )
        out.append(inst)
    return out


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
    routes = result.solution.node_id_routes(instance)
    _require(
        len(routes) == instance.n_robots,
        f"{where}: {len(routes)} routes for {instance.n_robots} robots",
    )
    served = sorted(v for r in routes for v in r)
    ids = sorted(instance.node_ids[int(s)] for s in instance.sites)
    _require(served == ids, f"{where}: the routes do not serve every site exactly once")
    if not instance.allow_idle:
        _require(all(routes), f"{where}: a robot is idle but idle robots are not allowed")
    costs = []
    for k, r in enumerate(routes):
        index = [instance.index_of(v) for v in r]
        tour = [instance.depot, *index, instance.depot]
        matrix = instance.costs_of(k)  # robot k's own costs, summed here arc by arc
        cost = math.fsum(float(matrix[a, b]) for a, b in zip(tour, tour[1:], strict=False))
        length = cost + math.fsum(float(instance.service_times[i]) for i in index)
        costs.append(cost)
        _require(
            instance.fits(length, k),
            f"{where}: robot {k}'s route length {length:.6g} exceeds its budget "
            f"{instance.budgets[k]:.6g}",
        )
        if instance.site_types is not None:
            carried = instance.robot_sensors[k]
            for i in index:
                _require(
                    instance.site_types[i] <= carried,
                    f"{where}: robot {k} serves site {instance.node_ids[i]}, which needs "
                    f"{', '.join(sorted(instance.site_types[i]))}, but carries "
                    f"{', '.join(sorted(carried)) or 'no sensor'}",
                )
    _require(
        result.metrics is not None
        and _close(result.metrics.total_cost, result.total_cost)
        and _close(result.total_cost, math.fsum(costs)),
        f"{where}: metrics missing or disagreeing with the solution's cost "
        f"(recomputed {math.fsum(costs):.9g})",
    )
    value = math.fsum(costs) if instance.objective is Objective.SUM else max(costs, default=0.0)
    _require(
        result.metrics.objective == instance.objective.value,
        f"{where}: metrics for objective {result.metrics.objective!r}, the instance's is "
        f"{instance.objective.value!r}",
    )
    _require(
        result.objective_value is not None and _close(result.objective_value, value),
        f"{where}: objective value ({instance.objective.value}) {result.objective_value} "
        f"recomputes to {value:.9g}",
    )
    if result.lower_bound is not None:
        _require(
            result.lower_bound <= value + 1e-6 * max(1.0, abs(value)),
            f"{where}: lower bound {result.lower_bound} exceeds the {instance.objective.value} "
            f"{value:.9g} of its own solution",
        )


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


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
    prepare = getattr(subject.make(), "prepare_for", None)
    if callable(prepare):  # loading code is not charged to a limit: here not to the wall either
        prepare(inst)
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


def _check_combination(
    subject: _Subject, combination: frozenset[str], fast_options: Mapping[str, Any]
) -> None:
    declared = capabilities_of(subject.make(**fast_options))
    name = combination_name(combination)
    instances = combination_instances(combination)
    if combination <= declared:
        for inst in instances:
            try:
                res = subject.solve(inst, options=fast_options, seed=1)
            except SolverError as exc:
                raise AssertionError(
                    f"{subject.label} declares {name} but refused {inst.name}: {exc}"
                ) from exc
            check_result(inst, res, subject.label)
            _require(
                res.solution is not None,
                f"{subject.label} declares {name} but found no solution on {inst.name} "
                f"({res.status}): {res.message}",
            )
            if subject.deterministic():
                again = subject.solve(inst, options=fast_options, seed=1)
                _require(
                    again.solution == res.solution and again.status is res.status,
                    f"{subject.label} on {inst.name}: seed 1 gave two different answers "
                    f"({res.status} {res.objective_value}, {again.status} "
                    f"{again.objective_value})",
                )
        return
    missing = [c for c in sorted(combination) if c not in declared]
    inst = instances[0]
    try:
        res = subject.solve(inst, options=fast_options, seed=1)
    except SolverError as exc:
        message = str(exc)
        _require(
            "\n" not in message.strip(),
            f"{subject.label} on {inst.name}: the refusal is not one line: {message!r}",
        )
        for need in missing:
            _require(
                re.search(FEATURE_WORDS.get(need, re.escape(need)), message, re.I) is not None,
                f"{subject.label} on {inst.name}: the refusal does not name {need}: {message}",
            )
        return
    raise AssertionError(
        f"{subject.label} does not declare {', '.join(missing)} but solved {inst.name} "
        f"({res.status}) instead of refusing it with a SolverError"
    )


def check_combination(
    solver: SolverSpec,
    combination: Iterable[str],
    fast_options: Mapping[str, Any] | None = None,
    *,
    options: Mapping[str, Any] | None = None,
) -> None:
    """The ``combinations`` check for one combination (an element of :data:`COMBINATIONS`):
    solved well if ``solver`` declares it in its ``capabilities``, else refused in one line
    naming what is missing. Arguments as for :func:`check_solver`."""
    combo = frozenset(combination)
    if combo not in COMBINATIONS:
        known = ", ".join(combination_name(c) for c in COMBINATIONS)
        raise ValueError(f"combination: unknown {combination_name(combo)}; known: {known}")
    _check_combination(_Subject(solver, options), combo, dict(fast_options or {}))


def check_combinations(
    subject: _Subject, instances: Sequence[Instance], fast_options: Mapping[str, Any]
) -> None:
    for combo in COMBINATIONS:
        _check_combination(subject, combo, fast_options)


Check = Callable[[_Subject, Sequence[Instance], Mapping[str, Any]], None]

#: The checks by name, in the order :func:`check_solver` runs them.
CHECKS: dict[str, Check] = {
    "valid": check_valid,
    "seed": check_seed,
    "time_limit": check_time_limit,
    "unknown_option": check_unknown_option,
    "no_solution": check_no_solution,
    "combinations": check_combinations,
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
