"""The ``mrta-opt`` command line.

    mrta-opt solve INSTANCE [--robots M] [--budget B] [--solver NAME] [--seed S]
                   [--time-limit T] [--allow-idle] [-O KEY=VALUE ...]
                   [--output out.json] [--sol out.sol] [--plot routes.png]
    mrta-opt solvers
    mrta-opt generate --sites 49 --robots 4 --budget 500 --seed S -o FILE

Bad input (files, fields, options) prints one line on stderr and exits with code 2; a budget
proven impossible to meet is bad input too. A solver that finds no solution exits with 1.
"""

from __future__ import annotations

import argparse
import ast
import os
import sys
from collections.abc import Sequence

from . import solvers
from .errors import InputError
from .io import results as results_io
from .io import tsplib
from .result import Status

EXIT_BAD_INPUT = 2
EXIT_NO_SOLUTION = 1


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, like every other bad input
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _budget(text: str) -> float | list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"budget: not a number or comma list: {text!r}") from None
    return values[0] if len(values) == 1 else values


def _option(text: str) -> tuple[str, object]:
    key, sep, raw = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"option: expected KEY=VALUE, got {text!r}")
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError):
        value = raw  # a bare word such as cbc or three_index
    return key.replace("-", "_"), value


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mrta-opt", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("solve", help="solve an instance file and print a summary")
    s.add_argument("instance", help="TSPLIB .tsp or CVRPLIB .vrp file")
    s.add_argument("--robots", type=int, help="number of robots (overrides VEHICLES)")
    s.add_argument(
        "--budget",
        type=_budget,
        help="route length budget, one value or one per robot as a comma list (overrides DISTANCE)",
    )
    s.add_argument("--solver", default="cluster-2opt", help="solver name (see `mrta-opt solvers`)")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--time-limit", type=float, help="seconds")
    s.add_argument("--allow-idle", action="store_true", help="robots may stay at the depot")
    s.add_argument(
        "--uncross",
        action="store_true",
        help="remove crossings between robots afterwards (tail exchanges within budgets)",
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
        help="a solver option (repeatable)",
    )
    s.add_argument(
        "--bound-time",
        type=float,
        default=solvers.registry.DEFAULT_BOUND_S,
        metavar="SECONDS",
        help="time for a lower bound (so the gap to it is known) when the solver gives "
        f"none; 0 skips it (default {solvers.registry.DEFAULT_BOUND_S:g}, as mrta_opt.solve)",
    )
    s.add_argument("--output", help="write the result as JSON")
    s.add_argument("--sol", help="write the routes in CVRPLIB .sol format")
    s.add_argument("--plot", help="write a plot of the routes (PNG, PDF, SVG)")
    s.add_argument("--plot-trace", help="write a plot of the search trace")
    s.add_argument(
        "--safety-radius",
        type=float,
        help="also check time-parameterised conflicts: robots closer than this at "
        "the same time (moving at the instance's speed)",
    )

    sub.add_parser("solvers", help="list the registered solvers")

    g = sub.add_parser("generate", help="write an instance of the paper's scenario")
    g.add_argument("--sites", type=int, default=49)
    g.add_argument("--robots", type=int, default=4)
    g.add_argument("--budget", type=float, help="route budget (default 500; none on a --map)")
    g.add_argument("--size", type=float, default=100.0, help="side of the square")
    g.add_argument("--map", help="put the depot and sites on free cells of this MovingAI map")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("-o", "--output", required=True, help="the .vrp file to write")
    return parser


def cmd_solve(args: argparse.Namespace) -> int:
    instance = tsplib.read(
        args.instance,
        robots=args.robots,
        budget=args.budget,
        allow_idle=True if args.allow_idle else None,
    )
    options = dict(args.option)
    for key in ("backend", "formulation"):
        if getattr(args, key) is not None:
            options[key] = getattr(args, key)
    solver = solvers.make(args.solver, **options)
    if args.bound_time < 0:
        raise InputError(f"--bound-time: must be >= 0 seconds, got {args.bound_time}")
    result = solvers.run(
        instance,
        solver,
        seed=args.seed,
        time_limit=args.time_limit,
        bound=args.bound_time or None,
        uncross=args.uncross,
    )
    print(
        f"instance {instance.name}: {instance.n_sites} sites, {instance.n_robots} robots, "
        f"budget {_budget_text(instance.budgets)}"
    )
    print(result.summary())
    if args.output:
        results_io.write_json(instance, result, args.output)
    if result.status is Status.INFEASIBLE:
        print(f"mrta-opt: error: {args.instance}: infeasible: {result.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if result.solution is None:
        print(f"mrta-opt: {args.solver} found no solution: {result.message}", file=sys.stderr)
        return EXIT_NO_SOLUTION
    found = None  # the conflicts, when checked, for the route plot
    if args.safety_radius is not None:
        from .conflicts import find_conflicts

        if instance.coords is None:
            raise InputError(f"--safety-radius: instance {instance.name} has no coordinates")
        if not args.safety_radius > 0:
            raise InputError(f"--safety-radius: must be > 0, got {args.safety_radius}")
        found = find_conflicts(instance, result.solution, radius=args.safety_radius)
        print(f"conflicts within {args.safety_radius:g} at the same time: {len(found)}")
        for c in found[:10]:
            print(
                f"  robots {c.a} and {c.b}: {c.start:.1f}-{c.end:.1f} s, closest "
                f"{c.distance:.2f} near ({c.point[0]:.1f}, {c.point[1]:.1f})"
            )
    if args.sol:
        results_io.write_sol(instance, result, args.sol)
    if args.plot or args.plot_trace:
        from . import plotting

        if args.plot:
            plotting.plot_routes(instance, result, args.plot, conflicts=found)
        if args.plot_trace:
            plotting.plot_trace(result, args.plot_trace)
    return 0


def _budget_text(budgets) -> str:
    values = sorted(set(budgets.tolist()))
    return ", ".join("unlimited" if v == float("inf") else f"{v:g}" for v in values)


def cmd_solvers(_: argparse.Namespace) -> int:
    table = solvers.available()
    width = max(map(len, table), default=0)
    for name, description in table.items():
        print(f"{name:<{width}}  {description}")
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    from .generate import grid_instance, paper_instance

    flags = f"--sites {args.sites} --robots {args.robots} --seed {args.seed}"
    if args.budget is not None:
        flags += f" --budget {args.budget:g}"
    if args.map:
        inst = grid_instance(args.map, args.sites, args.robots, args.budget, args.seed)
        grid_map = os.path.relpath(args.map, start=os.path.dirname(os.path.abspath(args.output)))
        comment = (
            f"mrta-opt generate --map {grid_map} {flags}; random free cells, numpy default_rng"
        )
        tsplib.write(inst, args.output, comment=comment, grid_map=grid_map)
    else:
        budget = 500.0 if args.budget is None else args.budget
        inst = paper_instance(args.sites, args.robots, budget, args.seed, args.size)
        comment = (
            f"mrta-opt generate {flags} --size {args.size:g}; uniform in [0,{args.size:g}]^2, "
            "depot (0,0), numpy default_rng"
        )
        tsplib.write(inst, args.output, comment=comment)
    print(
        f"wrote {args.output}: {inst.n_sites} sites, {inst.n_robots} robots, "
        f"budget {_budget_text(inst.budgets)}"
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    command = {"solve": cmd_solve, "solvers": cmd_solvers, "generate": cmd_generate}[args.command]
    try:
        return command(args)
    except InputError as exc:
        print(f"mrta-opt: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # output piped into e.g. head, which closed early
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
