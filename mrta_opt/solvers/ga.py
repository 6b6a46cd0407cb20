"""``ga``: a memetic genetic algorithm on giant tours (Prins 2004; the paper's GA baselines).

Chromosome
    A giant tour: a permutation of the sites. :func:`mrta_opt.search.split.split` cuts it
    optimally into one budget-feasible route per robot; the split's total cost is the fitness.
    Chromosomes no split can make feasible are discarded (but see the plain GA below).
Objectives and fleets
    ``ga`` honours the makespan objective, robots of their own (a speed or a cost matrix each)
    and task types. The split then gives the tour's pieces to the robots in their order, each
    priced in its robot's costs, within its budget and sensors; for the makespan it is a
    min-max split. The fitness is the objective's value of the routes' costs (each robot's
    own), and survivors, the best and the stall rule go by the objective's key (makespan: the
    longest route, ties by the total). A giant tour that task types cannot split in its order
    (a site before the robot that may serve it comes) is first regrouped: each site goes with
    the piece the split without types gives it, moved to the nearest robot by number that may
    serve it. The cheapest-insertion start inserts each site only into routes of robots that
    may serve it, in their own lengths. The memetic step keeps a local-search result only if it
    fits every budget and sensor and does not raise the key. On the default instance (min-sum,
    robots alike, no types) everything is as before, to the last bit.
Population
    ``population_size`` distinct chromosomes (no two within a relative ``1e-9`` in fitness and,
    for the makespan, in total). The initial ones are randomised constructions, in turn: sweeps
    by polar angle around the depot from a random start angle (when there are coordinates),
    randomised nearest-neighbour tours, random permutations, and randomised cheapest
    budget-feasible insertion (for budgets that bind hard); each is improved like an offspring.
    Where none of ``10 * population_size`` splits into routes within the budgets, the memetic
    GA starts from one plan: ``cluster-ls``'s clustered start with its budget repair
    (:meth:`_Search._clustered_start`).
Generation
    ``elite`` best chromosomes survive; the rest of the next population are offspring: two
    parents by tournament selection (``tournament_size``), order crossover (OX), a mutation
    (swap or inversion) with probability ``mutation_rate``, then with probability
    ``local_search_rate`` the memetic step: the shared local search of
    :mod:`mrta_opt.search.local_search` (2-opt, or-opt, relocate, swap, 2-opt*, budget-feasible
    moves only), the routes concatenated back into a giant tour and split again until the cost
    stops falling.
Stop
    After ``generations`` generations, after ``stall_generations`` without a better best, or
    when the time limit runs out (status ``TIME_LIMIT`` then, else ``FEASIBLE``). The clock is
    read between offspring, between the memetic step's descents and splits, and inside the
    descents; a split (O(n m) in the default case, milliseconds at 10,000 sites; O(n^2 m)
    without budgets otherwise) starts only if the time left exceeds the longest split so far.
    The first chromosome is always evaluated. The memetic GA then reorders the best solution's
    routes by chained Lin-Kernighan (:func:`mrta_opt.search.tsp.polish`; feasible whatever the
    instance asks, and never worse): in the last ``lk_share`` of a time limit (the generations
    stop before it), or with ``lk_kicks`` kicks per site of a route without one.
    The trace ``best_cost`` has the best objective value (the total cost, or the longest route
    for the makespan) after every generation (index 0: the initial population), ``time_s`` the
    seconds since the start of the solve at that point.

The paper's baselines
    The paper compares its K-means + 2-opt method with two GA baselines, which two options
    reproduce as it describes them (the defaults give the memetic GA above, unchanged).
    ``local_search=False`` is *Shao's GA*, a plain GA over all sites: no clustering, no memetic
    step, and an initial population of random permutations only. Random permutations of the
    paper's instances never split within the 500 m budgets (0 of 2,000 on paper-s0), so the
    plain GA keeps chromosomes no split makes feasible instead of discarding them: they are cut
    by a penalised split (minimum of cost + ``10`` × budget excess, per route) and rank behind
    every feasible chromosome, among themselves by that penalised cost (Deb's feasibility
    rule); ``best_cost`` in the trace is ``nan`` until a feasible one turns up, and without
    one the result is ``NO_SOLUTION`` (``TIME_LIMIT`` if the clock stopped it).
    ``smoothness_weight=w > 0`` is *Duan and Luo's GA*: the fitness that ranks, selects and
    tells chromosomes apart becomes distance + ``w`` × :func:`mrta_opt.metrics.turning_angle`
    (radians), so ``w`` is in cost units per radian. The split still cuts by distance, and the
    memetic step is off whatever ``local_search`` says (its moves weigh distance only and would
    undo the smoothness); ``local_search=False, smoothness_weight=w`` is the paper's baseline.
    It needs coordinates. The reported cost stays the distance; the trace gains ``best_fitness``
    and ``smoothness`` (the turning angle of the fittest chromosome) per generation, and
    ``best_cost`` is then the distance of the fittest chromosome, which may rise.
    What the paper leaves open, and what we chose: the population (30), the operators and rates
    (binary tournament, OX, a swap or an inversion with probability 0.3, two elites), the
    generations (up to 1000, 100 without improvement, or the clock), how sites are cut into
    routes (Prins' split), how budgets are met (the penalty above: a unit over budget weighs as
    ten units of distance; 1 and 100 did no better in a 2 s trial), and the smoothness weight
    (none given; ours defaults to 0; at ``w = 10`` the angle term on paper-s0, 10 × 45-80 rad,
    is of the order of the distance, 720-1,900).

Randomness comes only from the seed: the same seed and options give the same solution unless
the clock stopped the search.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import njit
from ..errors import SolverError
from ..instance import Instance
from ..metrics import turning_angle
from ..objective import ROBOT_COSTS, TASK_TYPES, Objective
from ..result import Result, Status
from ..search.local_search import LocalSearch, load_kernels, tiny_instance
from ..search.split import giant_tour, split
from ..search.split import load_kernel as load_split_kernel
from ..search.tsp import MERGE_SITES, load_merge, polish, worth_polishing
from ..search.tsp import load_kernel as load_lk
from ..solution import Solution
from .base import BaseSolver, Context
from .common import check_bool, check_int, check_number, check_probability
from .registry import register

#: Cost per unit of budget excess in the plain GA's penalised split (``local_search=False``).
BUDGET_PENALTY = 10.0


#: seeds of ``cluster-ls``'s start the GA tries when no construction meets the budgets
CLUSTER_SEEDS = 5


@register("ga")
@dataclass
class GeneticAlgorithm(BaseSolver):
    """Memetic GA: giant-tour chromosomes, Prins' optimal split, OX, mutation, local search.

    Parameters
    ----------
    population_size
        Chromosomes in the population, all distinct in fitness.
    elite
        Best chromosomes that survive into the next generation unchanged.
    tournament_size
        Chromosomes drawn for each tournament that picks a parent.
    mutation_rate
        Probability that an offspring is mutated (a swap or an inversion).
    local_search_rate
        Probability that an offspring gets the memetic local search.
    generations
        Generations at most (``None``: no limit but the stall and the clock).
    stall_generations
        Stop after this many generations without a better best (``None``: off).
    local_search
        ``False``: a plain GA (the paper's Shao baseline): random starts, no memetic step.
    smoothness_weight
        Fitness = distance + this × turning angle (rad); > 0 turns the memetic step off.
    lk_share
        Share of a time limit kept for chained Lin-Kernighan on the best solution's routes
        (:func:`mrta_opt.search.tsp.polish`; the memetic GA only).
    lk_kicks
        Without a time limit, chained LK's kicks per site of a route (0: no chained LK at all).
    merge_runs
        Chained-LK runs on a route of 200 to 2,000 sites, then merged: the best tour in the
        union of their edges, by a MIP (:func:`mrta_opt.search.tsp.merge_tours`; 1: one run, no
        merging).
    """

    population_size: int = 30
    elite: int = 2
    tournament_size: int = 2
    mutation_rate: float = 0.3
    local_search_rate: float = 1.0
    generations: int | None = 1000
    stall_generations: int | None = 100
    local_search: bool = True
    smoothness_weight: float = 0.0
    lk_share: float = 0.3
    lk_kicks: int = 3
    merge_runs: int = 4

    description = (
        "memetic genetic algorithm: giant tours split optimally (Prins), OX, mutation, local search"
    )
    #: Same seed and options give the same solution when generations or stall stop the search.
    deterministic_with_seed: ClassVar[bool] = True
    capabilities: ClassVar[frozenset[str]] = frozenset(
        {Objective.SUM.value, Objective.MAKESPAN.value, ROBOT_COSTS, TASK_TYPES}
    )

    def __post_init__(self) -> None:
        check_int("population_size", self.population_size, 2)
        check_int("elite", self.elite, 0)
        if self.elite >= self.population_size:
            raise SolverError(
                f"elite: must be < population_size {self.population_size}, got {self.elite}"
            )
        check_int("tournament_size", self.tournament_size, 1)
        check_probability("mutation_rate", self.mutation_rate)
        check_probability("local_search_rate", self.local_search_rate)
        check_int("generations", self.generations, 0, allow_none=True)
        check_int("stall_generations", self.stall_generations, 1, allow_none=True)
        check_bool("local_search", self.local_search)
        check_number("smoothness_weight", self.smoothness_weight, 0)
        check_number("lk_share", self.lk_share, 0, below=1)
        check_int("lk_kicks", self.lk_kicks, 0)
        check_int("merge_runs", self.merge_runs, 1, 16)

    def prepare(self) -> None:
        load_kernels()
        load_lk()
        load_split_kernel()  # the one kernel, for the hard and the penalised split alike
        for tiny in (tiny_instance(), tiny_instance(types=True)):  # the insertion kernel
            _insertion_tour(tiny, np.asarray(tiny.sites), lambda: False)

    def prepare_for(self, instance: Instance) -> None:
        self.prepare()
        load_kernels(instance)  # the memetic step's variant (types, makespan): not search time
        if self.merge_runs > 1 and instance.n_sites >= MERGE_SITES:  # routes to merge
            load_merge()

    def _solve(self, instance: Instance, ctx: Context) -> Result:
        w = float(self.smoothness_weight)
        if w > 0 and instance.coords is None:
            raise SolverError(
                f"smoothness_weight: needs site coordinates for turning angles; instance "
                f"{instance.name} has none (an {instance.edge_weight_type} matrix)"
            )
        rng = ctx.rng
        memetic = self.local_search and w == 0  # the memetic step weighs distance only
        search = _Search(
            instance,
            rng,
            self.local_search_rate if memetic else 0.0,
            ctx,
            plain=not self.local_search,
            smoothness_weight=w,
        )
        lk = memetic and self.lk_share > 0 and self.lk_kicks > 0 and worth_polishing(instance)
        if lk and ctx.time_limit is not None:  # the generations end where chained LK begins
            search.phase_end = ctx.time_limit * (1 - self.lk_share)
        pop = search.initial_population(self.population_size)
        if not pop:
            return Result(
                None,
                Status.NO_SOLUTION,
                message=(
                    "budget: the GA found no giant tour that splits into budget-feasible routes "
                    f"(tried {search.tried} constructions, the clustered start among them)"
                ),
            )
        trace: dict[str, list] = {"best_cost": [], "time_s": []}
        if w > 0:
            trace.update(best_fitness=[], smoothness=[])
        self._record(instance, pop[0], 0, trace, ctx)
        stall, gen, stop = 0, 0, "generations"
        max_gen = math.inf if self.generations is None else self.generations
        max_stall = math.inf if self.stall_generations is None else self.stall_generations
        while gen < max_gen:
            if stall >= max_stall:
                stop = "stall"
                break
            if search.out_of_time():
                stop = "time limit"
                break
            best_before = _rank(pop[0])
            nxt = pop[: self.elite]
            seen = {_identity(c) for c in nxt}
            attempts = 0
            while len(nxt) < len(pop) and attempts < 4 * len(pop):
                if search.out_of_time():
                    break
                attempts += 1
                a = self._tournament(pop, rng)
                b = self._tournament(pop, rng)
                child = _order_crossover(a.tour, b.tour, rng)
                if rng.random() < self.mutation_rate:
                    child = _mutate(child, rng)
                ind = search.evaluate(child)
                if ind is None or _identity(ind) in seen:
                    continue
                seen.add(_identity(ind))
                nxt.append(ind)
            # too few distinct offspring (or the clock): keep the best of the old population
            for ind in pop[self.elite :]:
                if len(nxt) >= len(pop):
                    break
                if _identity(ind) not in seen:
                    seen.add(_identity(ind))
                    nxt.append(ind)
            pop = sorted(nxt, key=_rank)
            gen += 1
            self._record(instance, pop[0], gen, trace, ctx)
            stall = 0 if _better(_rank(pop[0]), best_before) else stall + 1
            if search.out_of_time():
                stop = "time limit"
                break
        best = pop[0]
        if best.excess > 0:
            return Result(
                None,
                Status.TIME_LIMIT if stop == "time limit" else Status.NO_SOLUTION,
                trace=trace,
                message=(
                    "budget: the plain GA found no giant tour that splits into budget-feasible "
                    f"routes in {gen} generation(s) (least excess {best.excess:.6g}, stopped by "
                    f"{stop})"
                ),
            )
        routes = best.routes
        if lk:
            timed = ctx.time_limit is not None
            routes = polish(
                instance,
                routes,
                search.improve,
                seconds=max(0.0, ctx.time_left()) if timed else None,
                kicks_per_site=None if timed else self.lk_kicks,
                seed=ctx.seed,
                stop=ctx.expired if timed else None,
                merge_runs=self.merge_runs,
            )
            if timed:
                stop = "time limit"
        solution = Solution.from_indices(instance, routes)
        ctx.report(best_cost=search.value_of(solution))
        return Result(
            solution,
            Status.TIME_LIMIT if stop == "time limit" else Status.FEASIBLE,
            trace=trace,
            message=(
                "start: no construction met the budgets; population from the clustered start; "
                if search.clustered
                else ""
            )
            + f"stopped by {stop} after {gen} generation(s)",
        )

    def _tournament(self, pop: list[_Individual], rng: np.random.Generator) -> _Individual:
        picks = rng.integers(len(pop), size=self.tournament_size)
        return pop[int(picks.min())]  # pop is sorted by rank: the lowest index wins

    def _record(
        self, instance: Instance, best: _Individual, gen: int, trace: dict, ctx: Context
    ) -> None:
        """The trace and a progress report for the best chromosome after generation ``gen``."""
        feasible = best.excess == 0
        trace["best_cost"].append(best.cost if feasible else math.nan)
        trace["time_s"].append(ctx.elapsed())
        if "smoothness" in trace:
            trace["best_fitness"].append(best.fitness)
            trace["smoothness"].append(turning_angle(instance, best.routes))
        if feasible:
            ctx.report(best_cost=best.cost, generation=gen)
        else:
            ctx.report(generation=gen)


def _rank(ind: _Individual) -> tuple[bool, float, float]:
    """Sort key: feasible chromosomes first, each group by fitness, then (makespan) by the
    total (Deb's feasibility rule)."""
    return ind.excess > 0, ind.fitness, ind.tie


def _better(new: tuple, old: tuple) -> bool:
    """``new`` (a :func:`_rank`) ranks above ``old`` by more than rounding."""
    return new[0] < old[0] or (new[0] == old[0] and _less(new[1:], old[1:]))


def _less(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Key ``a`` (value, tie-break) is below ``b`` by more than rounding."""
    if a[0] < b[0] * (1 - 1e-12):
        return True
    return a[0] <= b[0] * (1 + 1e-12) and a[1] < b[1] * (1 - 1e-12)


def _identity(ind: _Individual) -> tuple[float, float]:
    """What tells chromosomes apart: fitness (and tie-break) to ten significant digits."""
    return _key(ind.fitness), _key(ind.tie)


def _key(cost: float) -> float:
    """``cost`` to ten significant digits (equal keys: the same cost up to rounding)."""
    if cost == 0 or not math.isfinite(cost):
        return float(cost)  # 10**309 decimals would turn 0 into nan, never equal to itself
    return float(np.round(cost, 9 - int(np.floor(np.log10(abs(cost))))))


@dataclass
class _Individual:
    tour: np.ndarray
    cost: float  # the routes' objective value: distance (sum) or longest route (makespan)
    routes: list[list[int]]
    fitness: float  # what ranks it: cost, + smoothness term, + budget penalty (plain GA)
    excess: float = 0.0  # budget excess of the routes (only the plain GA keeps them)
    tie: float = 0.0  # ranks equal fitness: the total (+ penalty) for makespan, else 0


class _Search:
    """Evaluation (split + memetic step + fitness) and initial population for one solve.

    ``plain``: random initial permutations only, and chromosomes no split makes feasible are
    kept, cut by the penalised split. ``smoothness_weight``: the turning-angle weight.

    The default instance (min-sum, robots alike, no task types) is searched exactly as it
    always was; otherwise fitness and every comparison go by the objective's key of the routes'
    costs, each route priced by its own robot.
    """

    def __init__(
        self,
        instance: Instance,
        rng: np.random.Generator,
        ls_rate: float,
        ctx: Context,
        plain: bool = False,
        smoothness_weight: float = 0.0,
    ) -> None:
        self.instance = instance
        self.rng = rng
        self.ls_rate = ls_rate
        self.ctx = ctx
        self.plain = plain
        self.smoothness_weight = smoothness_weight
        self.tried = 0
        #: whether the population started from :meth:`_clustered_start`
        self.clustered = False
        self.split_s = 0.0  # the longest split so far (ms at 10^4 sites; seconds if quadratic)
        self.phase_end: float | None = None  # seconds into the solve when the generations end
        self.improve = _improver(instance, ctx.expired if ctx.time_limit is not None else None)
        self.default = (
            instance.objective is Objective.SUM
            and not instance.robot_specific
            and instance.allowed is None
        )
        self.makespan = instance.objective is Objective.MAKESPAN
        # the same instance without task types: where a giant tour's pieces would go
        self.untyped = (
            instance.replace(site_types=None, robot_sensors=None)
            if instance.has_task_types
            else None
        )

    def out_of_time(self) -> bool:
        """True when the time left cannot fit another split (the clock, if there is one)."""
        if self.phase_end is not None and self.ctx.elapsed() >= self.phase_end:
            return True
        return self.ctx.time_left() <= self.split_s

    def _split(self, tour: np.ndarray, instance: Instance | None = None):
        t = time.perf_counter()
        out = split(self.instance if instance is None else instance, tour)
        self.split_s = max(self.split_s, time.perf_counter() - t)
        return out

    def _penalty_split(self, tour: np.ndarray) -> tuple[float, float, list[list[int]]] | None:
        t = time.perf_counter()
        out = _penalty_split(self.instance, tour, BUDGET_PENALTY)
        self.split_s = max(self.split_s, time.perf_counter() - t)
        return out

    def value_of(self, solution: Solution) -> float:
        """The objective value of a solution (its total cost on the default instance)."""
        if self.default:
            return solution.total_cost
        return self.instance.objective.evaluate(solution.route_costs)

    def evaluate(self, tour: np.ndarray) -> _Individual | None:
        cost, routes = self._split(tour)
        if not math.isfinite(cost) and self.untyped is not None and not self.out_of_time():
            tour = self._in_robot_order(tour)
            cost, routes = self._split(tour)
        excess = 0.0
        if not math.isfinite(cost):
            out = self._penalty_split(tour) if self.plain else None
            if out is None:
                return None
            cost, excess, routes = out
        elif self.ls_rate > 0 and self.rng.random() < self.ls_rate:
            if not self.default:
                return self._individual(self._educate(routes))
            for _ in range(50):  # improve, re-split; the cost never rises, so this ends
                if self.out_of_time():
                    break
                routes = self.improve(routes)
                if self.out_of_time():  # the routes are valid as they are; no time to re-split
                    break
                new_cost, new_routes = self._split(giant_tour(routes))
                if not new_cost < cost * (1 - 1e-12):
                    cost = min(cost, new_cost)
                    break
                cost, routes = new_cost, new_routes
            cost = sum(self.instance.route_cost(r) for r in routes)
        if not self.default:
            return self._individual(routes)
        fitness = float(cost) + BUDGET_PENALTY * excess
        if self.smoothness_weight > 0:
            fitness += self.smoothness_weight * turning_angle(self.instance, routes)
        return _Individual(giant_tour(routes), float(cost), routes, fitness, excess)

    # -- beyond the default instance ------------------------------------------------------------
    def _individual(self, routes: list[list[int]]) -> _Individual:
        """The chromosome of ``routes``, valued by the objective: each route in its robot's
        costs plus the budget penalty of its excess (plain GA), combined by the objective."""
        inst = self.instance
        limits = inst.budget_limits
        costs = inst.route_costs(routes)
        over = [
            max(0.0, inst.route_length(r, k) - limits[k]) if r else 0.0
            for k, r in enumerate(routes)
        ]
        excess = math.fsum(over)
        values = [c + BUDGET_PENALTY * e for c, e in zip(costs, over, strict=True)]
        fitness = inst.objective.evaluate(values)
        if self.smoothness_weight > 0:
            fitness += self.smoothness_weight * turning_angle(inst, routes)
        tie = math.fsum(values) if self.makespan else 0.0
        cost = inst.objective.evaluate(costs)
        return _Individual(giant_tour(routes), cost, routes, fitness, excess, tie)

    def _key_of(self, routes: list[list[int]]) -> tuple[float, float]:
        return self.instance.objective.key(self.instance.route_costs(routes))

    def _fits(self, routes: list[list[int]]) -> bool:
        """Each route within its robot's budget and sensors, every robot busy unless idle
        robots are allowed (what the memetic step must keep)."""
        inst = self.instance
        if not inst.allow_idle and not all(routes):
            return False
        for k, r in enumerate(routes):
            if r and not inst.fits(inst.route_length(r, k), k):
                return False
            if inst.allowed is not None and not inst.allowed[k, r].all():
                return False
        return True

    def _educate(self, routes: list[list[int]]) -> list[list[int]]:
        """The memetic step by the objective's key: local search, re-split, while the key
        falls; a local-search result that breaks a budget or a sensor, or raises the key, is
        not taken."""
        key = self._key_of(routes)
        for _ in range(50):
            if self.out_of_time():
                break
            better = self.improve(routes)
            better_key = self._key_of(better)
            if not _less(key, better_key) and self._fits(better):
                routes, key = better, better_key
            if self.out_of_time():
                break
            value, new_routes = self._split(giant_tour(routes))
            if not math.isfinite(value):
                break
            new_key = self._key_of(new_routes)
            if not _less(new_key, key):
                break
            routes, key = new_routes, new_key
        return routes

    def _in_robot_order(self, tour: np.ndarray) -> np.ndarray:
        """``tour`` regrouped so that task types let it split: each site goes with the piece
        the split without task types gives it (an equal share of the tour if none fits), moved
        to the nearest robot by number that may serve it, and the groups follow in robot order,
        each in tour order."""
        inst = self.instance
        m, n = inst.n_robots, len(tour)
        value, routes = self._split(tour, self.untyped)
        if math.isfinite(value):
            robot = np.repeat(np.arange(m), [len(r) for r in routes])
        else:
            robot = np.arange(n) * m // n
        gap = np.abs(np.arange(m)[:, None] - robot[None, :]).astype(float)
        robot = np.argmin(np.where(inst.allowed[:, tour], gap, np.inf), axis=0)
        return tour[np.argsort(robot, kind="stable")]

    # -- the initial population ---------------------------------------------------------------
    def initial_population(self, size: int) -> list[_Individual]:
        inst = self.instance
        pop: list[_Individual] = []
        seen: set[tuple[float, float]] = set()
        builders = [self._random_nearest, self._random_permutation, self._random_insertion]
        if inst.coords is not None:
            builders.insert(0, self._sweep)
        if self.plain:
            builders = [self._random_permutation]
        limit = 10 * size
        while len(pop) < size and self.tried < limit:
            if pop and self.out_of_time():
                break
            build = builders[self.tried % len(builders)]
            self.tried += 1
            tour = build()
            if pop and self.out_of_time():
                break
            ind = self.evaluate(tour)
            if ind is None or _identity(ind) in seen:
                continue
            seen.add(_identity(ind))
            pop.append(ind)
        if not pop and not self.plain:
            pop = self._clustered_start()
        return sorted(pop, key=_rank)

    def _clustered_start(self) -> list[_Individual]:
        """Where no construction splits into budget-feasible routes (budgets that bind hard:
        9 sites x 4 robots at 1-1.3 times the farthest round trip, 300 tried), the start of
        ``cluster-ls`` (:func:`~mrta_opt.search.clustering.paper_start`: K-means clusters
        routed by 2-opt with the paper's budget repair, four clustering seeds, then the greedy
        plan), from up to :data:`CLUSTER_SEEDS` seeds. Its giant tour splits back into those
        routes at least, so it is evaluated as an offspring is."""
        from ..search.clustering import paper_start

        stop = self.ctx.expired if self.ctx.time_limit is not None else None
        for _ in range(CLUSTER_SEEDS):
            if self.out_of_time():
                break
            routes, _ = paper_start(self.instance, int(self.rng.integers(2**31)), stop=stop)
            self.tried += 1
            if routes is None:
                continue
            ind = self.evaluate(giant_tour(routes))
            if ind is not None:
                self.clustered = True
                return [ind]
        return []

    def _sweep(self) -> np.ndarray:
        inst = self.instance
        d = inst.coords[inst.sites] - inst.coords[inst.depot]
        angle = (np.arctan2(d[:, 1], d[:, 0]) - self.rng.uniform(0, 2 * np.pi)) % (2 * np.pi)
        order = inst.sites[np.argsort(angle, kind="stable")]
        return order if self.rng.random() < 0.5 else order[::-1].copy()

    def _random_nearest(self) -> np.ndarray:
        inst, rng = self.instance, self.rng
        cost = inst.cost
        left = np.ones(inst.n_nodes, dtype=bool)
        left[inst.depot] = False
        at = inst.depot if rng.random() < 0.5 else int(rng.choice(inst.sites))
        tour = []
        if at != inst.depot:
            tour.append(at)
            left[at] = False
        while left.any():
            row = np.where(left, cost[at], np.inf)
            k = min(int(left.sum()), 3)
            near = np.argpartition(row, k - 1)[:k] if k > 1 else [int(np.argmin(row))]
            near = sorted(near, key=lambda v: row[v])
            at = int(near[0] if rng.random() < 0.7 or k == 1 else near[int(rng.integers(1, k))])
            tour.append(at)
            left[at] = False
        return np.array(tour, dtype=np.int64)

    def _random_permutation(self) -> np.ndarray:
        return self.rng.permutation(self.instance.sites)

    def _random_insertion(self) -> np.ndarray:
        """Sites in random order, each at its cheapest budget-feasible place in any route (one
        seed site per robot first) of a robot that may serve it, priced in that robot's
        lengths: finds feasible starts where budgets bind hard. Sites that fit nowhere go last,
        which makes the split fail and the chromosome be discarded (or, with task types,
        regrouped)."""
        inst = self.instance
        return _insertion_tour(inst, self.rng.permutation(inst.sites), self.ctx.expired)


def _insertion_tour(instance: Instance, order: np.ndarray, expired) -> np.ndarray:
    """:meth:`_Search._random_insertion` for the site order ``order``; ``expired()`` is read
    every :data:`_INSERT_CHUNK` sites, and once it is true the rest go last, in their order."""
    inst = instance
    limits, depot, allowed = inst.budget_limits, inst.depot, inst.allowed
    m = min(inst.n_robots, len(order))
    if allowed is None:
        routes = [[int(v)] for v in order[:m]] + [[] for _ in range(inst.n_robots - m)]
        rest = [int(v) for v in order[m:]]
    else:  # each robot's seed: the first site in the order that it may serve
        taken = np.zeros(inst.n_nodes, dtype=bool)
        routes = []
        for k in range(inst.n_robots):
            mine = order[allowed[k, order] & ~taken[order]]
            routes.append([int(mine[0])] if len(mine) else [])
            taken[routes[-1]] = True
        rest = [int(v) for v in order if not taken[v]]
    used = np.array([inst.route_length(r, k) for k, r in enumerate(routes)], dtype=float)
    m_all = inst.n_robots
    R = np.zeros((m_all, len(order) + 1), dtype=np.int64)
    L = np.zeros(m_all, dtype=np.int64)
    for k, r in enumerate(routes):
        R[k, : len(r)] = r
        L[k] = len(r)
    may = allowed
    if may is None:
        may = np.ones((m_all, inst.n_nodes), dtype=np.bool_)
        may.setflags(write=False)  # as the instance's: one compiled kernel for both
    todo = np.array(rest, dtype=np.int64)
    left = np.zeros(len(todo), dtype=np.int64)
    n_left = 0
    lengths = np.ascontiguousarray(inst.class_lengths)
    robot_class = np.ascontiguousarray(inst.robot_class, dtype=np.int64)
    lim = np.ascontiguousarray(limits, dtype=float)
    for start in range(0, len(todo), _INSERT_CHUNK):
        if expired():  # the rest go last, in random order
            left[n_left : n_left + len(todo) - start] = todo[start:]
            n_left += len(todo) - start
            break
        stop = min(start + _INSERT_CHUNK, len(todo))
        n_left = _insert_sites(
            todo, start, stop, R, L, used, lengths, robot_class, may, lim, depot, left, n_left
        )
    placed = [R[k, : L[k]].tolist() for k in range(m_all)]
    return np.concatenate([giant_tour(placed), left[:n_left]]).astype(np.int64)


#: Sites :func:`_insert_sites` places between two reads of the clock.
_INSERT_CHUNK = 256


@njit(cache=True)
def _insert_sites(
    todo, start, stop, R, L, used, lengths, robot_class, allowed, limits, depot, left, n_left
):  # pragma: no cover - compiled
    """Cheapest budget-feasible insertion of ``todo[start:stop]``, in that order, into the
    routes ``R[k, :L[k]]`` (lengths ``used``), each priced in its robot's length matrix; the
    first cheapest place wins (robots, then positions, in order). Sites that fit nowhere are
    appended to ``left``; returns the new count of ``left``."""
    m = L.shape[0]
    for idx in range(start, stop):
        v = todo[idx]
        best, bk, bp = np.inf, -1, -1
        for k in range(m):
            if not allowed[k, v]:
                continue
            c = robot_class[k]
            n_k = L[k]
            best_k, at = np.inf, -1
            for p in range(n_k + 1):
                a = depot if p == 0 else R[k, p - 1]
                b = depot if p == n_k else R[k, p]
                add = lengths[c, a, v] + lengths[c, v, b] - lengths[c, a, b]
                if used[k] + add <= limits[k] and add < best_k:
                    best_k, at = add, p
            if at >= 0 and best_k < best:
                best, bk, bp = best_k, k, at
        if bk < 0:
            left[n_left] = v
            n_left += 1
            continue
        for q in range(L[bk], bp, -1):
            R[bk, q] = R[bk, q - 1]
        R[bk, bp] = v
        L[bk] += 1
        used[bk] += best
    return n_left


def _penalty_split(
    instance: Instance, tour: np.ndarray, penalty: float
) -> tuple[float, float, list[list[int]]] | None:
    """The cut of a giant tour into one route per robot best for the objective of the route
    values cost + ``penalty`` × budget excess (each robot's excess over its budget limit):
    ``(cost, excess, routes)`` with the total cost and the summed excess, or ``None`` when the
    fleet cannot take the tour at all (more robots than sites, or task types that rule the
    order out)."""
    limits = instance.budget_limits
    if len(tour) == 0:
        return None
    value, routes = split(instance, tour, penalty=float(penalty))
    if not np.isfinite(value):
        return None
    cost = sum(instance.route_cost(r, q) for q, r in enumerate(routes))
    excess = sum(
        max(0.0, instance.route_length(r, q) - limits[q]) for q, r in enumerate(routes) if r
    )
    return float(cost), float(excess), routes


def _improver(instance: Instance, stop=None):
    """The memetic step: routes in, improved budget-feasible routes out (never costlier).

    One :class:`~mrta_opt.search.local_search.LocalSearch` state (arrays, neighbour lists) is
    built on the first call and reloaded with each offspring. Each descent ends early when
    ``stop()`` (the clock) is true.
    """
    state: LocalSearch | None = None

    def improve(routes: list[list[int]]) -> list[list[int]]:
        nonlocal state
        if state is None:
            state = LocalSearch(instance, routes)
        else:
            state.load(routes)
        state.descend(stop=stop)
        return state.routes

    return improve


def _order_crossover(p1: np.ndarray, p2: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """OX: keep ``p1[a:b]``, fill the other positions with ``p2``'s order from ``b`` on."""
    n = len(p1)
    if n < 3:
        return p1.copy()
    a, b = np.sort(rng.choice(n + 1, size=2, replace=False))
    seg = p1[a:b]
    rot = np.roll(p2, -b)
    rest = rot[~np.isin(rot, seg)]
    child = np.empty_like(p1)
    child[a:b] = seg
    tail = n - b
    child[b:] = rest[:tail]
    child[:a] = rest[tail:]
    return child


def _mutate(tour: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Swap two sites, or invert a segment, with equal odds."""
    t = tour.copy()
    if len(t) < 2:
        return t
    i, j = np.sort(rng.choice(len(t), size=2, replace=False))
    if rng.random() < 0.5:
        t[i], t[j] = t[j], t[i]
    else:
        t[i : j + 1] = t[i : j + 1][::-1]
    return t
