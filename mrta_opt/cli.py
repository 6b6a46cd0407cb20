"""The mrta-opt command line: solve instance files, list the solvers, generate instances.

    mrta-opt solve INSTANCE [--robots M] [--budget B] [--solver NAME] [--seed S]
                   [--time-limit T] [--allow-idle] [-O KEY=VALUE ...] [-q | -v]
                   [--output out.json] [--sol out.sol] [--plot routes.png]
                   [--safety-radius R [--schedule [--max-delay SECONDS]]]
    mrta-opt solvers [-v] [NAME]
    mrta-opt generate --sites 49 --robots 4 --budget 500 --seed S -o FILE

Everything but the results goes to stderr: progress while a solve runs (a header, then a line
per new best cost or bound and a heartbeat at least every few seconds; ``-q`` silences it,
``-v`` adds stages and each event's fields), warnings, and errors as one line each. The
library logs through :mod:`logging` under the ``mrta_opt`` logger; only this module attaches a
handler. The exit codes are :data:`EXIT_CODES`.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import logging
import math
import os
import re
import shlex
import sys
import threading
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import __version__, solvers
from .errors import InputError, InternalError, ResourceError, ValidationError
from .io import results as results_io
from .io import tsplib
from .metrics import gap as relative_gap
from .objective import FEATURES, Objective
from .result import Status

EXIT_SOLVED = 0
EXIT_NO_SOLUTION = 1
EXIT_BAD_INPUT = 2
EXIT_OUT_OF_MEMORY = 3
EXIT_INTERNAL_ERROR = 4
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143

#: What each exit code means, as ``--help`` and the README list them.
EXIT_CODES = {
    EXIT_SOLVED: "a solution (optimal, feasible, or the best found within the time limit)",
    EXIT_NO_SOLUTION: "no solution found, nothing proven (the solver failed or ran out of time)",
    EXIT_BAD_INPUT: "bad input: a file, field, option or output path, or an instance proven "
    "infeasible",
    EXIT_OUT_OF_MEMORY: "out of memory (the line says how much was asked for and what is free)",
    EXIT_INTERNAL_ERROR: "internal error: a bug in mrta-opt (-v shows the traceback)",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C)",
    EXIT_TERMINATED: "terminated (SIGTERM; `mrta-opt bench`: rerun the command to resume)",
}

#: Seconds before progress is shown: a solve shorter than this prints none (unless -v).
PROGRESS_DELAY_S = 1.0
#: Shortest interval between two progress lines: at most four a second.
PROGRESS_INTERVAL_S = 0.25
#: Longest interval without a progress line while a solve runs (a heartbeat line then).
HEARTBEAT_S = 4.5

log = logging.getLogger("mrta_opt.cli")


def _epilog() -> str:
    return "exit codes:\n" + "\n".join(f"  {code:<3}  {text}" for code, text in EXIT_CODES.items())


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, like every other bad input
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's layout and shows every default that says something."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "%(default)" in text
            or not action.option_strings
            or action.default in (None, False, [], argparse.SUPPRESS)
        ):
            return text
        return text + " (default: %(default)s)"


def _budget(text: str) -> float | list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"budget: not a number or comma list: {text!r}") from None
    return values[0] if len(values) == 1 else values


#: bare words read as Python's constants in any case (``-O warm_start=none``), as the sweep's
#: ``none`` budgets are
_WORDS = {"none": None, "true": True, "false": False}


def _option(text: str) -> tuple[str, object]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"option: expected KEY=VALUE, got {text!r}")
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError):  # a bare word such as cbc or three_index
        value = _WORDS.get(raw.strip().lower(), raw)
    return key.replace("-", "_"), value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="mrta-opt",
        description=__doc__.split("\n")[0],
        epilog=_epilog(),
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"mrta-opt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    talk = argparse.ArgumentParser(add_help=False)
    loud = talk.add_mutually_exclusive_group()
    loud.add_argument(
        "-q", "--quiet", action="store_true", help="print only the results (and errors)"
    )
    loud.add_argument(
        "-v", "--verbose", action="store_true", help="more detail on stderr (and tracebacks)"
    )

    s = sub.add_parser(
        "solve",
        help="solve an instance file and print a summary",
        description="Solve an instance file and print a summary (stdout); progress, warnings "
        "and errors go to stderr.",
        epilog=_epilog(),
        formatter_class=_Formatter,
        parents=[talk],
    )
    s.add_argument("instance", help="TSPLIB .tsp or CVRPLIB .vrp file")
    s.add_argument("--robots", type=int, help="number of robots (overrides VEHICLES)")
    s.add_argument(
        "--budget",
        type=_budget,
        help="route length budget, one value or one per robot as a comma list (overrides DISTANCE)",
    )
    s.add_argument("--solver", default="cluster-ls", help="solver name (see `mrta-opt solvers`)")
    s.add_argument("--seed", type=int, default=0, help="seed of every random choice")
    s.add_argument("--time-limit", type=float, metavar="SECONDS", help="seconds of search")
    s.add_argument("--allow-idle", action="store_true", help="robots may stay at the depot")
    s.add_argument(
        "--objective",
        choices=[o.value for o in Objective],
        help="minimise the sum of the route costs (Eq. 1) or the longest route (makespan, "
        "ties broken by the total); overrides the file's OBJECTIVE (default: sum)",
    )
    s.add_argument(
        "--ignore-capacity",
        action="store_true",
        help="solve a capacitated CVRPLIB file (CAPACITY and DEMAND_SECTION) without its "
        "capacities, which are otherwise refused",
    )
    s.add_argument(
        "--uncross",
        action="store_true",
        help="remove crossings between robots afterwards (tail exchanges within budgets)",
    )
    s.add_argument(
        "--no-matrix",
        action="store_true",
        help="hold no n x n cost matrix: costs computed from the coordinates when needed, for "
        "instances too large for one (100,000 sites); solvers with that capability only "
        "(`--solver sweep`)",
    )
    s.add_argument("--backend", help="exact solvers: the MILP backend (e.g. cbc, scip, highs)")
    s.add_argument("--formulation", help="exact solvers: the formulation")
    s.add_argument(
        "-O",
        "--option",
        type=_option,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a solver option (repeatable; `mrta-opt solvers NAME` lists them): the value a "
        "Python literal, none/true/false in any case, or a bare word",
    )
    s.add_argument(
        "--bound-time",
        type=float,
        default=solvers.registry.DEFAULT_BOUND_S,
        metavar="SECONDS",
        help="time for a lower bound (so the gap to it is known) when the solver gives "
        "none; 0 skips it (default: %(default)g, as mrta_opt.solve)",
    )
    s.add_argument("--output", metavar="FILE", help="write the result as JSON")
    s.add_argument("--sol", metavar="FILE", help="write the routes in CVRPLIB .sol format")
    s.add_argument("--plot", metavar="FILE", help="write a plot of the routes (PNG, PDF, SVG)")
    s.add_argument("--plot-trace", metavar="FILE", help="write a plot of the search trace")
    s.add_argument(
        "--safety-radius",
        type=float,
        help="also check time-parameterised conflicts: robots closer than this at "
        "the same time (moving at the instance's speed)",
    )
    s.add_argument(
        "--schedule",
        action="store_true",
        help="with --safety-radius: find departure times and waits along the routes so that "
        "no two robots are closer than the radius at the same time; prints the delays, the "
        "new makespan (seconds) and the conflicts before and after",
    )
    s.add_argument(
        "--max-delay",
        type=float,
        metavar="SECONDS",
        help="with --schedule: the most each robot may finish late (default: unlimited, so a "
        "schedule always exists); exit 1 if none is found within it",
    )

    v = sub.add_parser(
        "solvers",
        help="list the registered solvers (-v or NAME: with their options)",
        description="List the registered solvers; with -v or a NAME, each solver's options "
        "(-O KEY=VALUE) with their defaults.",
        formatter_class=_Formatter,
        parents=[talk],
    )
    v.add_argument("name", nargs="?", help="show this solver only, with its options")

    g = sub.add_parser(
        "generate",
        help="write an instance of the paper's scenario",
        description="Write an instance of the paper's scenario (or on a grid map).",
        formatter_class=_Formatter,
        parents=[talk],
    )
    g.add_argument("--sites", type=int, default=49, help="number of sites, depot excluded")
    g.add_argument("--robots", type=int, default=4, help="number of robots")
    g.add_argument(
        "--budget",
        type=float,
        help="route budget, inf for unlimited (default: the paper's 500 in its scenario, 49 "
        "sites, 4 robots, --size 100, no --map; otherwise unlimited, so the instance is solvable)",
    )
    g.add_argument("--size", type=float, default=100.0, help="side of the square")
    g.add_argument("--map", help="put the depot and sites on free cells of this MovingAI map")
    g.add_argument("--seed", type=int, default=0, help="seed of the drawn points")
    g.add_argument(
        "--types",
        help="measurement types of the tasks, comma-separated (e.g. A,B,C): each site gets "
        "--types-per-site of them, drawn uniformly after the points (default: homogeneous tasks)",
    )
    g.add_argument(
        "--types-per-site",
        type=int,
        default=1,
        metavar="K",
        help="distinct types per site with --types: K tasks at each site, done in one visit",
    )
    g.add_argument(
        "--sensors",
        help="the types each robot carries with --types: one group per robot, groups "
        "separated by ';' and types by ',' (quote it: 'A;B;C;A,B,C'); a group 'all' carries "
        "every type, an empty one none, a single group is every robot's (default: all)",
    )
    g.add_argument(
        "--speeds",
        help="per-robot speeds, comma-separated (e.g. 1,1,1.5,2; one value for all): robot k's "
        "cost is length / speed, so budgets are travel times",
    )
    g.add_argument(
        "--objective",
        choices=["sum", "makespan"],
        help="the objective the file states (OBJECTIVE; default sum, which writes no line)",
    )
    g.add_argument("-o", "--output", required=True, help="the .vrp file to write")

    w = sub.add_parser(
        "model",
        help="write Eq. 1 of an instance as an LP or MPS file for any MILP solver",
        description="Write Eq. 1 of an instance (three-index arcs, MTZ orders, its budgets, "
        "objective, robot costs and task types) as a CPLEX LP or free MPS file, for any MILP "
        "solver. The file is complete: no lazy cuts are needed to solve it. Makespan files "
        "minimise the longest route only (milp breaks its ties by the total itself).",
        formatter_class=_Formatter,
        parents=[talk],
    )
    w.add_argument("instance", help="TSPLIB .tsp or CVRPLIB .vrp file")
    w.add_argument("--write", required=True, metavar="FILE", help="the model file: *.lp or *.mps")
    w.add_argument("--robots", type=int, help="number of robots (overrides VEHICLES)")
    w.add_argument("--budget", type=_budget, help="route length budget (overrides DISTANCE)")
    w.add_argument("--allow-idle", action="store_true", help="robots may stay at the depot")
    w.add_argument("--objective", choices=[o.value for o in Objective], help="overrides the file's")
    w.add_argument(
        "--ignore-capacity", action="store_true", help="as for solve: capacities not modelled"
    )

    r = sub.add_parser(
        "replan",
        help="replan a solved plan at a time: new sites, cancelled sites, failed robots",
        description="Replan the plan of a `mrta-opt solve --output` record at a time T: sites "
        "reached by T stay served, each robot finishes its leg and goes on from the node it "
        "reaches, a failed robot stops where it is and its sites go to the others, new sites "
        "join, cancelled ones are dropped, budgets shrink by what each robot has travelled. "
        "Prints the new routes; robots are numbered from 0, sites by their ids.",
        epilog=_epilog(),
        formatter_class=_Formatter,
        parents=[talk],
    )
    r.add_argument("plan", help="the JSON record of `mrta-opt solve FILE --output PLAN.json`")
    r.add_argument(
        "--at", type=float, required=True, metavar="T", help="seconds since the robots set out"
    )
    r.add_argument(
        "--add-sites",
        metavar="FILE",
        help="new sites: lines 'ID X Y [TYPE ...]' (# comments), or a .tsp/.vrp whose nodes "
        "but the depot are the new sites",
    )
    r.add_argument(
        "--fail-robot",
        type=int,
        action="append",
        default=[],
        metavar="K",
        help="robot K (from 0) stops at T where it is (repeatable)",
    )
    r.add_argument("--cancel", metavar="ID,...", help="site ids nobody need serve any more")
    r.add_argument("--solver", default="cluster-ls", help="solver name (see `mrta-opt solvers`)")
    r.add_argument("--seed", type=int, default=0, help="seed of every random choice")
    r.add_argument("--time-limit", type=float, metavar="SECONDS", help="seconds of search")
    r.add_argument(
        "-O",
        "--option",
        type=_option,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a solver option (repeatable; `mrta-opt solvers NAME` lists them): the value a "
        "Python literal, none/true/false in any case, or a bare word",
    )
    r.add_argument(
        "--bound-time",
        type=float,
        default=solvers.registry.DEFAULT_BOUND_S,
        metavar="SECONDS",
        help="time for a lower bound on the remaining problem; 0 skips it (default: %(default)g)",
    )
    r.add_argument("--output", metavar="FILE", help="write the replan as JSON")

    from .study import bench_cli, results_cli  # light modules: heavy imports are in the commands

    bench_cli.add_parser(sub, [talk], _Formatter)
    results_cli.add_parsers(sub, [talk], _Formatter)
    return parser


# --- solve -----------------------------------------------------------------------------------


def check_output_path(path: str, flag: str) -> None:
    """Raise :class:`InputError` unless ``path`` can be written (before any work is done).

    Opens it for appending (which changes nothing in an existing file) and removes it again if
    it did not exist, so every reason a write would fail (no directory, no permission, a
    read-only file system) shows now, in one line.
    """
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{flag} {path}: cannot write: is a directory")
    existed = p.exists()
    try:
        with open(p, "a"):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc)
        if isinstance(exc, FileNotFoundError | NotADirectoryError):
            reason = f"no directory {str(p.parent)!r}"
        raise InputError(f"{flag} {path}: cannot write: {reason}") from None
    if not existed:
        p.unlink(missing_ok=True)


def _check_outputs(args: argparse.Namespace) -> None:
    for flag, path in [
        ("--output", args.output),
        ("--sol", args.sol),
        ("--plot", args.plot),
        ("--plot-trace", args.plot_trace),
    ]:
        if path is None:
            continue
        if flag.startswith("--plot"):
            from .plotting import image_format

            try:
                image_format(path)
            except InputError as exc:
                raise InputError(f"{flag} {exc}") from None
        check_output_path(path, flag)


class ProgressLog:
    """The ``progress`` hook of a solve, shown as log lines (``mrta_opt.cli`` logger, INFO).

    Modelled on PyVRP's and SCIP's logs: a header, then one line per event with the wall time
    since the solve began (code loading included), the best cost, the bound and the gap. Events
    come from the solver's thread; lines are written at most every :data:`PROGRESS_INTERVAL_S`
    (a later event replaces one not yet shown), not before the search has run for
    :data:`PROGRESS_DELAY_S` unless verbose (so a quick solve in a fresh process, most of it
    loading code, shows none), and a daemon thread adds a heartbeat line after
    :data:`HEARTBEAT_S` without one, until :meth:`stop`. Verbose lines add each event's other
    fields (stage, generation, ...).
    """

    def __init__(self, intro: str, *, verbose: bool = False) -> None:
        self.intro, self.verbose = intro, verbose
        self.delay = 0.0 if verbose else PROGRESS_DELAY_S
        self.start = time.perf_counter()
        self.search_start: float | None = None  # set by searching(), or the first event
        self.best: float | None = None
        self.bound: float | None = None
        self.what = "no solution yet"
        self.fields: dict[str, Any] = {}
        self.pending = False
        self.last_line: float | None = None
        self.lines = 0
        self.phase = "searching"
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="mrta-opt-progress", daemon=True)

    def __enter__(self) -> ProgressLog:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def __call__(self, event: dict[str, Any]) -> None:
        now = time.perf_counter()
        with self._lock:
            if self.search_start is None:
                self.search_start = now
            news = []
            best, bound = event.get("best_cost"), event.get("bound")
            if best is not None and (self.best is None or float(best) < self.best):
                self.best = float(best)
                news.append("new best")
            if bound is not None and (self.bound is None or float(bound) > self.bound):
                self.bound = float(bound)
                news.append("new bound")
            stage = event.get("stage")
            if stage:
                news.append(str(stage))
            self.fields = {
                k: v for k, v in event.items() if k not in ("time", "best_cost", "bound", "stage")
            }
            if news or self.verbose:
                self.what = ", ".join(news) or "event"
                self.pending = True
                self._emit_if_due(now)

    def searching(self) -> None:
        """The solver's code is loaded: its search starts now."""
        with self._lock:
            self.search_start = time.perf_counter()

    def end_search(self) -> None:
        """The solver returned: what follows (uncross, lower bound, validation) is not search."""
        with self._lock:
            self.phase = "after the search: lower bound, validation"

    def stop(self) -> None:
        """End the heartbeat; show a last event not yet shown, if lines were shown before."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        with self._lock:
            if self.pending and (self.lines or self.verbose):
                self._line(time.perf_counter())

    def _beat(self) -> None:
        while not self._stop.wait(min(PROGRESS_INTERVAL_S, HEARTBEAT_S)):
            now = time.perf_counter()
            with self._lock:
                if self._stop.is_set():
                    return
                if self.pending:
                    self._emit_if_due(now)
                elif self._due(now) and (
                    self.last_line is None or now - self.last_line >= HEARTBEAT_S
                ):
                    if self.best is not None or self.bound is not None:
                        self.what = self.phase
                    self._line(now, heartbeat=True)

    def _due(self, now: float) -> bool:
        """Whether lines may be shown: the search has run for the delay, or loading code has
        taken a heartbeat's time."""
        if self.search_start is None:
            return now - self.start >= max(self.delay, HEARTBEAT_S)
        return now - self.search_start >= self.delay

    def _emit_if_due(self, now: float) -> None:
        if not self._due(now):
            return
        if self.last_line is not None and now - self.last_line < PROGRESS_INTERVAL_S:
            return
        self._line(now)

    def _line(self, now: float, heartbeat: bool = False) -> None:
        if not self.lines:
            log.info(self.intro)
            log.info(f"{'time':>9} {'best':>14} {'bound':>14} {'gap':>8}  event")
        gap = "-"
        if self.best is not None and self.bound is not None:
            gap = f"{100 * relative_gap(self.best, self.bound):.2f}%"
        what = self.what if self.search_start is not None else "loading code"
        if heartbeat and self.phase != "searching":
            what = self.phase
        if self.verbose and self.fields and not heartbeat:
            what += "  " + " ".join(f"{k}={_short(v)}" for k, v in self.fields.items())
        log.info(
            f"{now - self.start:>8.1f}s {_num(self.best):>14} {_num(self.bound):>14} {gap:>8}  "
            f"{what}"
        )
        self.lines += 1
        self.last_line = now
        self.pending = False


def _num(x: float | None) -> str:
    """Costs in a column: two decimals, so that successive lines line up."""
    if x is None or not math.isfinite(x):
        return "-"
    return f"{x:.2f}" if abs(x) < 1e12 else f"{x:.6g}"


def _short(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


class _Watched:
    """A solver that tells the progress log when its code is loaded and when its search ends.

    It loads the code first (``prepare()``, which costs nothing once done), so that the log
    knows when the search begins, and adds those seconds to the result's ``load_s``.
    """

    def __init__(self, solver: Any, progress: ProgressLog) -> None:
        self._solver, self._progress = solver, progress

    def __getattr__(self, name: str) -> Any:
        return getattr(self._solver, name)

    def solve(self, instance, **kwargs):
        prepare = getattr(self._solver, "prepare", None)
        loading = time.perf_counter()
        if callable(prepare):
            prepare()
        loaded = time.perf_counter() - loading
        self._progress.searching()
        try:
            result = self._solver.solve(instance, **kwargs)
        finally:
            self._progress.end_search()
        result.load_s = (result.load_s or 0.0) + loaded
        return result


def _warn_about_limits(args: argparse.Namespace, solver: Any) -> None:
    """Say once what the solver will not do of what was asked."""
    name = getattr(solver, "name", args.solver)
    if args.time_limit is not None and not getattr(solver, "honours_time_limit", True):
        log.warning(
            f"--time-limit: {name} does not honour a time limit; it may run past "
            f"{args.time_limit:g} s"
        )
    if args.allow_idle and getattr(solver, "uses_every_robot", False):
        others = [
            n
            for n in solvers.available()
            if inspect.isclass(f := solvers.get(n))
            and issubclass(f, solvers.BaseSolver)
            and not f.uses_every_robot
        ]
        log.warning(
            f"--allow-idle: {name} gives every robot a route whenever it can, so idle robots "
            f"will not lower its cost; {', '.join(others)} can leave robots idle"
        )


def cmd_solve(args: argparse.Namespace) -> int:
    _check_outputs(args)
    if args.bound_time < 0:
        raise InputError(f"--bound-time: must be >= 0 seconds, got {args.bound_time}")
    options = dict(args.option)
    for key in ("backend", "formulation"):
        if getattr(args, key) is not None:
            options[key] = getattr(args, key)
    solver = solvers.make(args.solver, **options)
    solvers.base.check_time_limit(args.time_limit)  # a bad limit is bad input, before reading
    solvers.base.check_seed(args.seed)
    _check_schedule_flags(args)
    instance = tsplib.read(
        args.instance,
        robots=args.robots,
        budget=args.budget,
        allow_idle=True if args.allow_idle else None,
        ignore_capacity=args.ignore_capacity,
        objective=args.objective,
        matrix=not args.no_matrix,
    )
    solvers.base.check_capabilities(solver, instance)  # before any search: one line, exit 2
    if args.no_matrix and (args.uncross or args.safety_radius is not None):
        flag = "--uncross" if args.uncross else "--safety-radius"
        raise InputError(f"{flag}: needs the cost matrix; not with --no-matrix")
    if args.safety_radius is not None and instance.coords is None:
        raise InputError(f"--safety-radius: instance {instance.name} has no coordinates")
    _warn_about_limits(args, solver)
    name = getattr(solver, "name", args.solver)
    limit = "none" if args.time_limit is None else f"{args.time_limit:g} s"
    intro = (
        f"mrta-opt {__version__}: {name} on {instance.name} ({instance.n_sites} sites, "
        f"{instance.n_robots} robots), time limit {limit}, seed {args.seed}"
    )
    progress = None
    if log.isEnabledFor(logging.INFO):
        progress = ProgressLog(intro, verbose=log.isEnabledFor(logging.DEBUG))
        progress.__enter__()
    try:
        result = solvers.run(
            instance,
            solver if progress is None else _Watched(solver, progress),
            seed=args.seed,
            time_limit=args.time_limit,
            progress=progress,
            bound=args.bound_time or None,
            uncross=args.uncross,
        )
    finally:
        if progress is not None:
            progress.stop()
    print(
        f"instance {instance.name}: {instance.n_sites} sites, {instance.n_robots} robots, "
        f"budget {_budget_text(instance.budgets)}"
    )
    print(result.summary(instance))
    found = None  # the conflicts, when checked, for the route plot
    checked = scheduled = unschedulable = None
    if args.safety_radius is not None and result.solution is not None:
        found, checked, scheduled, unschedulable = _conflicts_and_schedule(args, instance, result)
    if args.output:
        results_io.write_json(
            instance,
            result,
            args.output,
            instance_file=os.path.abspath(args.instance),
            time_limit=args.time_limit,
            uncross=args.uncross,
            bound_time=args.bound_time,
            options=solvers.registry.effective_options(solver, options),
            conflicts=checked,
            schedule=_schedule_record(instance, scheduled, unschedulable),
        )
    if result.status is Status.INFEASIBLE:
        print(f"mrta-opt: error: {args.instance}: infeasible: {result.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if result.solution is None:
        # the reason is in the summary above: said once
        print(f"mrta-opt: {name} found no solution ({result.status.value})", file=sys.stderr)
        return EXIT_NO_SOLUTION
    if args.sol:
        results_io.write_sol(instance, result, args.sol)
    if args.plot or args.plot_trace:
        from . import plotting

        if args.plot:
            plotting.plot_routes(instance, result, args.plot, conflicts=found)
            if scheduled is not None:
                plotting.plot_timeline(scheduled, timeline_path(args.plot))
        if args.plot_trace:
            plotting.plot_trace(result, args.plot_trace)
    if unschedulable is not None:
        print(f"mrta-opt: --schedule: {unschedulable}", file=sys.stderr)
        return EXIT_NO_SOLUTION
    return EXIT_SOLVED


def timeline_path(plot: str) -> str:
    """Where ``--plot FILE --schedule`` writes the timeline: ``routes.png`` ->
    ``routes-timeline.png``."""
    p = Path(plot)
    return str(p.with_name(f"{p.stem}-timeline{p.suffix}"))


def _schedule_record(instance, scheduled, unschedulable) -> dict[str, Any] | None:
    if scheduled is not None:
        return scheduled.to_dict(instance)
    if unschedulable is None:
        return None
    u = unschedulable
    return {
        "status": "unschedulable",
        "message": str(u),
        "robot": u.robot,
        "other": u.other,
        "point": list(u.point),
        "time": u.time,
        "max_delay": u.max_delay,
    }


def _check_schedule_flags(args: argparse.Namespace) -> None:
    if args.safety_radius is not None and not args.safety_radius > 0:
        raise InputError(f"--safety-radius: must be > 0, got {args.safety_radius}")
    if args.schedule and args.safety_radius is None:
        raise InputError("--schedule: needs --safety-radius R, the distance robots keep apart")
    if args.max_delay is not None:
        if not args.schedule:
            raise InputError("--max-delay: only with --schedule")
        if not args.max_delay >= 0:
            raise InputError(f"--max-delay: must be >= 0 seconds, got {args.max_delay}")
    if args.schedule and args.plot:
        check_output_path(timeline_path(args.plot), "--plot (its timeline)")


def _conflicts_and_schedule(args: argparse.Namespace, instance, result):
    """Check the conflicts and, with ``--schedule``, find a schedule and check it again;
    print both. Returns the conflicts before, the JSON ``conflicts`` object, the schedule (or
    ``None``) and the :class:`~mrta_opt.execution.schedule.Unschedulable` that stopped it (or
    ``None``)."""
    from .conflicts import find_conflicts

    radius = args.safety_radius
    found = find_conflicts(instance, result.solution, radius=radius)
    print(f"conflicts within {radius:g} at the same time: {len(found)}")
    _print_conflicts(found)
    checked: dict[str, Any] = {"radius": radius, "depot_clearance": radius, "before": len(found)}
    if not args.schedule:
        return found, checked, None, None
    from .execution.schedule import Unschedulable, find_schedule

    try:
        scheduled = find_schedule(
            instance, result.solution, radius, max_delay=args.max_delay, seed=args.seed
        )
    except Unschedulable as exc:
        checked["after"] = None
        return found, checked, None, exc
    after = find_conflicts(instance, result.solution, radius=radius, schedule=scheduled)
    checked["after"] = len(after)
    print(
        f"schedule: makespan {scheduled.makespan_before:.2f} s -> {scheduled.makespan_after:.2f} "
        f"s (+{scheduled.makespan_increase:.2f} s), sum of delays {scheduled.sum_of_delays:.2f} s "
        f"(order {' '.join(map(str, scheduled.order))}, best of {scheduled.orders_tried} tried, "
        f"{1000 * scheduled.runtime_s:.0f} ms; planned {scheduled.plan_radius:g} apart every "
        f"{scheduled.step:g} s, so at least {radius:g} at every moment)"
    )
    ids = instance.node_ids
    for r in scheduled.robots:
        if not r.arrivals:
            continue
        waits = ", ".join(
            f"{w.seconds:.2f} s at "
            + (f"site {ids[w.node]}" if w.node is not None else f"({w.point[0]:g}, {w.point[1]:g})")
            for w in r.waits
        )
        print(
            f"  robot {r.robot}: leaves at {r.departure:.2f} s"
            + (f", waits {waits}" if waits else "")
            + f", back at {r.finish:.2f} s (+{r.delay:.2f} s)"
        )
    print(f"conflicts within {radius:g} at the same time after the schedule: {len(after)}")
    _print_conflicts(after)
    return found, checked, scheduled, None


def _print_conflicts(found) -> None:
    for c in found[:10]:
        print(
            f"  robots {c.a} and {c.b}: {c.start:.1f}-{c.end:.1f} s, closest "
            f"{c.distance:.2f} near ({c.point[0]:.1f}, {c.point[1]:.1f})"
        )


# --- replan ----------------------------------------------------------------------------------


def cmd_replan(args: argparse.Namespace) -> int:
    import json

    from .execution import replan
    from .io.sites import read_sites
    from .io.solutions import read_plan

    if args.output:
        check_output_path(args.output, "--output")
    if not (math.isfinite(args.at) and args.at >= 0):
        raise InputError(f"--at: must be a time >= 0 seconds, got {args.at:g}")
    if args.bound_time < 0:
        raise InputError(f"--bound-time: must be >= 0 seconds, got {args.bound_time}")
    solver = solvers.make(args.solver, **dict(args.option))
    solvers.base.check_time_limit(args.time_limit)
    solvers.base.check_seed(args.seed)
    instance, plan = read_plan(args.plan)
    m = instance.n_robots
    for k in args.fail_robot:
        if not 0 <= k < m:
            raise InputError(f"--fail-robot: {k} is not a robot of {args.plan} (0..{m - 1})")
    cancel = []
    for word in (args.cancel or "").split(","):
        if not word.strip():
            continue
        try:
            v = instance.index_of(int(word))
        except (ValueError, InputError):
            raise InputError(
                f"--cancel: {word.strip()!r} is not a site id of {instance.name}"
            ) from None
        if v == instance.depot:
            raise InputError(f"--cancel: {word.strip()} is the depot of {instance.name}")
        cancel.append(v)
    try:
        new = read_sites(args.add_sites) if args.add_sites else None
    except InputError as exc:
        raise InputError(f"--add-sites {exc}") from None
    flags = {"new sites": f"--add-sites {args.add_sites}", "at_time": "--at"}
    try:
        rp = replan(
            instance,
            plan,
            at_time=args.at,
            new_sites=None if new is None else new.coords,
            new_site_ids=None if new is None else new.ids,
            new_site_types=None if new is None else new.types,
            cancelled_sites=cancel,
            failed_robots=args.fail_robot,
            solver=solver,
            seed=args.seed,
            time_limit=args.time_limit,
            bound=args.bound_time or None,
        )
    except InputError as exc:
        field, _, rest = str(exc).partition(": ")
        if field in flags:
            raise InputError(f"{flags[field]}: {rest}") from None
        raise InputError(f"{args.plan}: {exc}") from None
    result, ext = rp.result, rp.extended
    ids = ext.node_ids
    print(
        f"replan of {instance.name} at {args.at:g} s: {len(rp.failed)} failed robot(s), "
        f"{len(rp.new_sites)} new site(s), {len(rp.cancelled)} cancelled, "
        f"{rp.instance.n_sites} site(s) left (robots' start sites included)"
    )
    # the remaining problem's own robot lines number its robots its own way: left out
    print("\n".join(x for x in result.summary(rp.instance).splitlines() if not x.startswith("  ")))
    totals, routes = rp.totals, rp.node_id_routes()
    for k in range(m):
        state = "failed" if k in rp.failed else f"at {ids[rp.starts[k]]}"
        line = f"  robot {k}: served {len(rp.served[k])}, {state}, travelled {rp.travelled[k]:.6g}"
        if routes is not None:
            head = " ".join(map(str, routes[k][:12])) + (" ..." if len(routes[k]) > 12 else "")
            line += (
                f"; new route {len(routes[k])} sites, total {totals[k]:.6g} of budget "
                f"{_budget_text(ext.budgets[k : k + 1])}: {head}"
            )
        print(line)
    if args.output:
        results_io._write(args.output, json.dumps(replan_record(rp, args), indent=2) + "\n")
    if result.status is Status.INFEASIBLE:
        print(
            f"mrta-opt: error: {args.plan}: infeasible at {args.at:g} s: {result.message}",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    if result.solution is None:
        print(
            f"mrta-opt: {result.solver} found no solution ({result.status.value})", file=sys.stderr
        )
        return EXIT_NO_SOLUTION
    return EXIT_SOLVED


def replan_record(rp, args: argparse.Namespace) -> dict[str, Any]:
    """What ``mrta-opt replan --output`` writes: the changes, then per robot what it served,
    where it goes on from, what it travelled, its new route (site ids), and the totals."""
    ext, result = rp.extended, rp.result
    ids = ext.node_ids
    routes, totals, remaining = rp.node_id_routes(), rp.totals, rp.remaining
    robots = []
    for k in range(ext.n_robots):
        budget = float(ext.budgets[k])
        robots.append(
            {
                "robot": k,
                "failed": k in rp.failed,
                "served": [ids[v] for v in rp.served[k]],
                "start": ids[rp.starts[k]],
                "travelled": rp.travelled[k],
                "route": None if routes is None else routes[k],
                "remaining": None if remaining is None else float(remaining[k]),
                "total": None if totals is None else float(totals[k]),
                "budget": budget if math.isfinite(budget) else None,
            }
        )
    if ext.coords is None:
        new = [{"id": ids[v]} for v in rp.new_sites]
    else:
        new = [
            {"id": ids[v], "x": float(ext.coords[v, 0]), "y": float(ext.coords[v, 1])}
            for v in rp.new_sites
        ]
    return {
        "plan": os.path.abspath(args.plan),
        "instance": ext.name,
        "at_time": rp.at_time,
        "failed_robots": list(rp.failed),
        "cancelled": [ids[v] for v in rp.cancelled],
        "new_sites": new,
        "solver": result.solver,
        "seed": result.seed,
        "status": result.status.value,
        "remaining_cost": result.total_cost,
        "lower_bound": result.lower_bound,
        "gap": result.gap,
        "runtime_s": result.runtime_s,
        "robots": robots,
        "message": result.message,
        "version": __version__,
    }


def _budget_text(budgets) -> str:
    values = sorted(set(budgets.tolist()))
    return ", ".join("unlimited" if v == float("inf") else f"{v:g}" for v in values)


# --- solvers ---------------------------------------------------------------------------------


def option_table(name: str) -> list[tuple[str, str, str]]:
    """``(option, default, one line)`` for each option of solver ``name``: names and defaults
    from its dataclass fields (or signature), the line from the numpydoc ``Parameters``
    section of its docstring."""
    factory = solvers.get(name)
    docs = parameter_docs(inspect.getdoc(factory) or "")
    rows = []
    if dataclasses.is_dataclass(factory):
        for f in dataclasses.fields(factory):
            if not f.init:
                continue
            if f.default is not dataclasses.MISSING:
                default = repr(f.default)
            elif f.default_factory is not dataclasses.MISSING:
                default = repr(f.default_factory())
            else:
                default = "(required)"
            rows.append((f.name, default, docs.get(f.name, "")))
    else:
        try:
            params = inspect.signature(factory).parameters.values()
        except (TypeError, ValueError):
            params = []
        for p in params:
            if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD):
                default = "(required)" if p.default is p.empty else repr(p.default)
                rows.append((p.name, default, docs.get(p.name, "")))
    return rows


_ROLE = re.compile(r":[\w:]+:`~?([^`<]*?)(?:\s*<[^>]*>)?`")


def parameter_docs(doc: str) -> dict[str, str]:
    """The first sentence of each entry of a numpydoc ``Parameters`` section, markup removed."""
    lines = doc.splitlines()
    start = next(
        (
            k + 2
            for k in range(len(lines) - 1)
            if lines[k].strip() == "Parameters" and set(lines[k + 1].strip()) == {"-"}
        ),
        None,
    )
    if start is None:
        return {}
    entries: dict[str, list[str]] = {}
    names: list[str] = []
    for k in range(start, len(lines)):
        line = lines[k]
        underline = lines[k + 1].strip() if k + 1 < len(lines) else ""
        if line.strip() and underline and set(underline) == {"-"}:
            break  # the next section
        if not line.strip():
            continue
        if not line[0].isspace():
            names = [n.strip() for n in line.split(":")[0].split(",") if n.strip()]
            for n in names:
                entries[n] = []
        else:
            for n in names:
                entries[n].append(line.strip())
    return {n: _first_sentence(" ".join(parts)) for n, parts in entries.items()}


def _first_sentence(text: str) -> str:
    text = _ROLE.sub(lambda m: m.group(1).rsplit(".", 1)[-1], text)
    text = text.replace("``", "`").replace("`", "")
    m = re.search(r"\.(\s+[A-Z(]|$)", text)
    return text[: m.start() + 1] if m else text


CAPABILITY_ORDER = (*(o.value for o in Objective), *FEATURES)


def cmd_solvers(args: argparse.Namespace) -> int:
    if args.name:
        table = {args.name: solvers.registry._describe(solvers.get(args.name))}
    else:
        table = solvers.available()
    width = max(map(len, table), default=0)
    for name, description in table.items():
        print(f"{name:<{width}}  {description}")
        if not (args.verbose or args.name):
            continue
        factory = solvers.get(name)
        caps = solvers.base.capabilities_of(factory)
        print("    supports: " + ", ".join(c for c in CAPABILITY_ORDER if c in caps))
        if getattr(factory, "uses_every_robot", False):
            print("    gives every robot a route whenever it can (--allow-idle changes nothing)")
        if not getattr(factory, "honours_time_limit", True):
            print("    may run past a time limit")
        rows = option_table(name)
        if not rows:
            print("    (no options)")
            continue
        left = [f"{opt} = {default}" for opt, default, _ in rows]
        w = max(map(len, left))
        for text, (_, _, line) in zip(left, rows, strict=True):
            print(f"    {text:<{w}}  {line}".rstrip())
    return 0


# --- generate --------------------------------------------------------------------------------


def cmd_model(args: argparse.Namespace) -> int:
    from .models.export import FORMATS, write_model

    if Path(args.write).suffix.lower() not in FORMATS:
        raise InputError(f"--write: {args.write}: the suffix must be one of {', '.join(FORMATS)}")
    check_output_path(args.write, "--write")
    instance = tsplib.read(
        args.instance,
        robots=args.robots,
        budget=args.budget,
        allow_idle=True if args.allow_idle else None,
        ignore_capacity=args.ignore_capacity,
        objective=args.objective,
    )
    path = write_model(instance, args.write)
    print(
        f"wrote {path}: Eq. 1 of {instance.name} ({instance.n_sites} sites, {instance.n_robots} "
        f"robots, objective {instance.objective.value})"
    )
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    from .generate import default_budget, write_grid, write_uniform

    # written from the drawn points: no distance matrix, no paths (the solve's reader finds them)
    default = None if args.map else default_budget(args.sites, args.robots, args.size)
    budget = default if args.budget is None else args.budget
    flags = f"--sites {args.sites} --robots {args.robots} --seed {args.seed}"
    if budget is not None and (budget != float("inf") or default is not None):
        flags += f" --budget {budget:g}"
    options = {
        "types": args.types,
        "types_per_site": args.types_per_site,
        "sensors": args.sensors,
        "speeds": args.speeds,
        "objective": args.objective,
    }
    if args.types is not None:
        flags += f" --types {shlex.quote(args.types)}"
    if args.types_per_site != 1:
        flags += f" --types-per-site {args.types_per_site}"
    if args.sensors is not None:
        flags += f" --sensors {shlex.quote(args.sensors)}"
    if args.speeds is not None:
        flags += f" --speeds {shlex.quote(args.speeds)}"
    if args.objective not in (None, "sum"):
        flags += f" --objective {args.objective}"
    if args.map:
        grid_map = os.path.relpath(args.map, start=os.path.dirname(os.path.abspath(args.output)))
        comment = (
            f"mrta-opt generate --map {grid_map} {flags}; random free cells, numpy default_rng"
        )
        write_grid(
            args.output, args.map, args.sites, args.robots, budget, args.seed, comment, **options
        )
    else:
        comment = (
            f"mrta-opt generate {flags} --size {args.size:g}; uniform in [0,{args.size:g}]^2, "
            "depot (0,0), numpy default_rng"
        )
        write_uniform(
            args.output, args.sites, args.robots, budget, args.seed, args.size, comment, **options
        )
    shown = "unlimited" if budget is None or budget == float("inf") else f"{budget:g}"
    print(f"wrote {args.output}: {args.sites} sites, {args.robots} robots, budget {shown}")
    return 0


# --- main ------------------------------------------------------------------------------------


class _Format(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        text = super().format(record)
        if record.levelno >= logging.WARNING:
            return f"mrta-opt: {record.levelname.lower()}: {text}"
        return text


def _bytes(n: float) -> str:
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if n >= size:
            return f"{n / size:.2f} {unit}"
    return f"{n / 2**10:.1f} KiB"


def memory_message(exc: MemoryError) -> str:
    """One line for an allocation that failed: what was asked for, what is free, what fits."""
    from .instance import available_memory

    free = available_memory()
    shape, dtype = getattr(exc, "shape", None), getattr(exc, "dtype", None)
    if shape is not None and dtype is not None:
        import numpy as np

        itemsize = np.dtype(dtype).itemsize
        asked = (
            f"asked for {_bytes(math.prod(shape) * itemsize)} (a "
            f"{' x '.join(map(str, shape))} {np.dtype(dtype).name} array)"
        )
    else:
        itemsize = 8
        asked = "an allocation failed" + (f" ({exc})" if str(exc) else "")
        shape = None
    if free is None:
        return f"out of memory: {asked}; use a smaller instance or a machine with more memory"
    fits = ""
    if shape is not None and len(shape) == 2 and shape[0] == shape[1]:
        fits = f"; an n x n matrix of these fits up to about n = {int(math.sqrt(free / itemsize))}"
    return (
        f"out of memory: {asked}, but only {_bytes(free)} is available (MemAvailable){fits}; "
        "use a smaller instance or a machine with more memory"
    )


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from .study import bench_cli, results_cli

    command = {
        "solve": cmd_solve,
        "solvers": cmd_solvers,
        "generate": cmd_generate,
        "model": cmd_model,
        "replan": cmd_replan,
        **bench_cli.COMMANDS,
        **results_cli.COMMANDS,
    }[args.command]
    package = logging.getLogger("mrta_opt")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Format("%(message)s"))
    saved = package.level, package.propagate
    package.addHandler(handler)
    package.setLevel(
        logging.ERROR if args.quiet else logging.DEBUG if args.verbose else logging.INFO
    )
    package.propagate = False  # the command line's handler alone writes the lines
    try:
        return command(args)
    except ResourceError as exc:  # too large for this machine, found before trying
        hint = ""
        if "cost matrix" in str(exc) and getattr(args, "no_matrix", None) is False:
            hint = "; --no-matrix --solver sweep needs no matrix"
        print(f"mrta-opt: error: {exc}{hint}", file=sys.stderr)
        return EXIT_OUT_OF_MEMORY
    except InputError as exc:
        print(f"mrta-opt: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError as exc:  # numpy's _ArrayMemoryError too
        if args.verbose:
            traceback.print_exc()
        print(f"mrta-opt: error: {memory_message(exc)}", file=sys.stderr)
        return EXIT_OUT_OF_MEMORY
    except BrokenPipeError:  # output piped into e.g. head, which closed early
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("mrta-opt: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001  (InternalError, ValidationError, anything else)
        if args.verbose:
            traceback.print_exc()
        kind = (
            "a solver returned a wrong solution"
            if isinstance(exc, ValidationError)
            else (
                "a proof contradicted a solution"
                if isinstance(exc, InternalError)
                else "unexpected"
            )
        )
        print(
            f"mrta-opt: internal error ({kind}; a bug in mrta-opt, please report it): "
            f"{type(exc).__name__}: {_one_line(exc)}"
            + ("" if args.verbose else " (-v shows the traceback)"),
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR
    finally:
        package.removeHandler(handler)
        package.setLevel(saved[0])
        package.propagate = saved[1]


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or "(no message)"


if __name__ == "__main__":
    sys.exit(main())
