"""``mrta-opt evaluate`` and ``mrta-opt results``: score solutions from elsewhere, read the store.

    mrta-opt evaluate INSTANCE SOLUTION [--robots M] [--budget B] [--allow-idle]
                      [--store DB] [--bound-time S] [--output out.json]
    mrta-opt results import INSTANCE SOLUTION... --solver NAME [--robots M] [--budget B]
                      [--allow-idle] [--runtime S] [--store results.db]
    mrta-opt results summary [--store results.db] [--by solver,n_sites,...]
    mrta-opt results export (--csv FILE | --parquet FILE) [--store results.db]

Light at import (the CLI builds its parser from here): the work is in
:mod:`mrta_opt.study.results`, imported by the commands.
"""

from __future__ import annotations

import argparse
import math
import os
import textwrap
from collections.abc import Callable

DEFAULT_STORE = "results.db"


def add_parsers(sub, parents: list[argparse.ArgumentParser], formatter) -> None:
    """Add the ``results`` and ``evaluate`` sub-commands to ``sub``."""
    from .. import cli
    from ..solvers.registry import DEFAULT_BOUND_S

    def fleet(p: argparse.ArgumentParser) -> None:
        p.add_argument("instance", help="TSPLIB .tsp or CVRPLIB .vrp file")
        p.add_argument("--robots", type=int, help="number of robots (overrides VEHICLES)")
        p.add_argument(
            "--budget",
            type=cli._budget,
            help="route length budget, one value or one per robot as a comma list "
            "(overrides DISTANCE)",
        )
        p.add_argument("--allow-idle", action="store_true", help="robots may stay at the depot")
        p.add_argument(
            "--ignore-capacity",
            action="store_true",
            help="read a capacitated CVRPLIB file without its capacities (as solve does)",
        )

    formats = "CVRPLIB .sol, LKH-3 mTSP .tour (nodes above n are depot copies) or the .json of "
    formats += "`mrta-opt solve --output`"
    e = sub.add_parser(
        "evaluate",
        help="check and score a solution made elsewhere",
        description=_wrap(
            "Check a solution file against an instance and print its figures as "
            f"`mrta-opt solve` does, with the gap to the best bound known. SOLUTION: {formats}. "
            "Exit 0 if it is a valid solution, 2 if not (one line says why)."
        ),
        epilog=cli._epilog(),
        formatter_class=formatter,
        parents=parents,
    )
    fleet(e)
    e.add_argument("solution", help="the solution file (.sol, .tour, .json)")
    e.add_argument(
        "--store",
        metavar="DB",
        help="a results store: the bound is the best its rows proved on this problem, and the "
        "best cost they found is shown",
    )
    e.add_argument(
        "--bound-time",
        type=float,
        default=DEFAULT_BOUND_S,
        metavar="SECONDS",
        help="time for a lower bound when no store gives one; 0 skips it (default: %(default)g)",
    )
    e.add_argument("--output", metavar="FILE", help="write the result as JSON (as solve does)")

    r = sub.add_parser(
        "results",
        help="the results store: import solutions, summarise, export",
        description="Read and fill a results store (an SQLite file; `mrta-opt bench` writes one).",
        formatter_class=formatter,
    )
    actions = r.add_subparsers(dest="results_command", required=True, metavar="ACTION")
    store_help = "the results store"

    i = actions.add_parser(
        "import",
        help="store solution files as rows of a solver of their own",
        description=_wrap(
            "Store each solution file as a row of --solver (source import): two files "
            "are two rows, the same file again is the same row. Every file is checked before "
            f"anything is written. SOLUTION: {formats}."
        ),
        formatter_class=formatter,
        parents=parents,
    )
    fleet(i)
    i.add_argument("solutions", nargs="+", metavar="SOLUTION", help="solution files")
    i.add_argument("--solver", required=True, help="the name the rows go under (e.g. lkh3)")
    i.add_argument(
        "--runtime",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="the seconds each solution took, if known (default: 0, unknown)",
    )
    i.add_argument("--store", default=DEFAULT_STORE, help=store_help + " (created if missing)")

    s = actions.add_parser(
        "summary",
        help="a table per solver: runs, solved, optimal, best, gaps with 95%% CI",
        description=_wrap(
            "Per solver (or --by columns): runs, problems, share solved, proven "
            "optimal, problems solved best (ties count for each), mean gap to the best bound with "
            "its 95% Student-t confidence interval, max gap, mean excess over the best cost, mean "
            "crossings and runtime."
        ),
        formatter_class=formatter,
        parents=parents,
    )
    s.add_argument("--store", default=DEFAULT_STORE, help=store_help)
    s.add_argument(
        "--by",
        default="solver",
        metavar="COLUMNS",
        help="group by these columns, a comma list (e.g. solver,n_sites)",
    )

    x = actions.add_parser(
        "export",
        help="write every row with its gap columns as CSV or Parquet",
        description=_wrap(
            "Write every row of the store with its gap columns (best_cost, best_bound, optimum, "
            "gap, excess)."
        ),
        formatter_class=formatter,
        parents=parents,
    )
    w = actions.add_parser(
        "show",
        help="one row again: re-validated, its summary, optionally its routes drawn",
        description=_wrap(
            "Rebuild one row's instance (its file, or the generated instance it records), "
            "re-validate its routes, print its summary as `mrta-opt solve` does, and with --plot "
            "draw them. KEY: the row's key or its first characters (at least 6; `results export` "
            "lists the keys)."
        ),
        formatter_class=formatter,
        parents=parents,
    )
    w.add_argument("key", help="the row's key, or a prefix of it")
    w.add_argument("--store", default=DEFAULT_STORE, help=store_help)
    w.add_argument("--plot", metavar="FILE", help="write a plot of the routes (PNG, PDF, SVG)")

    where = x.add_mutually_exclusive_group(required=True)
    where.add_argument("--csv", metavar="FILE", help="write CSV")
    where.add_argument("--parquet", metavar="FILE", help="write Parquet (needs pyarrow)")
    x.add_argument("--store", default=DEFAULT_STORE, help=store_help)


def _wrap(text: str) -> str:
    return textwrap.fill(text, width=79)


# -- commands -----------------------------------------------------------------------------------
def _instance(args: argparse.Namespace):
    from ..io import tsplib

    return tsplib.read(
        args.instance,
        robots=args.robots,
        budget=args.budget,
        allow_idle=True if args.allow_idle else None,
        ignore_capacity=args.ignore_capacity,
    )


def cmd_evaluate(args: argparse.Namespace) -> int:
    from .. import cli
    from ..io import results as results_io
    from ..io.solutions import FORMATS, read_solution, solution_format
    from ..study.store import Store
    from .results import evaluate_solution

    if args.output:
        cli.check_output_path(args.output, "--output")
    store = None if args.store is None else Store(args.store, create=False)
    try:
        instance = _instance(args)
        fmt = solution_format(args.solution)
        solution = read_solution(instance, args.solution, fmt)
        name = os.path.basename(args.solution)
        result = evaluate_solution(
            instance, solution, store=store, bound_time=args.bound_time, solver=name
        )
    finally:
        if store is not None:
            store.close()
    print(
        f"instance {instance.name}: {instance.n_sites} sites, {instance.n_robots} robots, "
        f"budget {cli._budget_text(instance.budgets)}"
    )
    print(
        f"solution {args.solution} ({FORMATS[fmt]}): valid, {solution.robots_used} of "
        f"{instance.n_robots} robots used"
    )
    # the summary's first line is the solver's (name, status, time): nothing to say here
    print(result.summary().split("\n", 1)[1])
    if args.output:
        results_io.write_json(
            instance,
            result,
            args.output,
            instance_file=os.path.abspath(args.instance),
            bound_time=args.bound_time,
            options={"file": name},
        )
    return cli.EXIT_SOLVED


def cmd_import(args: argparse.Namespace) -> int:
    from .results import import_solutions

    instance = _instance(args)
    new = import_solutions(
        args.store,
        instance,
        args.solutions,
        solver=args.solver,
        runtime_s=args.runtime,
        instance_file=args.instance,
    )
    n = len(new)
    print(
        f"imported {n} solution{'s' if n != 1 else ''} of {instance.name} as {args.solver} "
        f"into {args.store}: {sum(new)} new, {n - sum(new)} stored already"
    )
    return 0


def cmd_summary(args: argparse.Namespace) -> int:
    from .results import summary

    keys = [k.strip() for k in args.by.split(",") if k.strip()]
    table = summary(args.store, by=keys)
    if table.empty:
        print(f"{args.store}: no rows")
        return 0
    print(format_table(table.reset_index(), keys))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .. import cli
    from .results import export

    fmt, path = ("csv", args.csv) if args.csv else ("parquet", args.parquet)
    cli.check_output_path(path, f"--{fmt}")
    n = export(args.store, path, format=fmt)
    print(f"wrote {n} row{'s' if n != 1 else ''} of {args.store} to {path}")
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from .. import cli
    from .results import find_row, result_of

    if args.plot:
        from ..plotting import image_format

        image_format(args.plot)
        cli.check_output_path(args.plot, "--plot")
    row = find_row(args.store, args.key)
    instance, result = result_of(row)
    print(f"row {row['key']} of {args.store}: {row['source']}, {row['created']} on {row['host']}")
    print(
        f"instance {instance.name}: {instance.n_sites} sites, {instance.n_robots} robots "
        f"({row['instance_file']})"
    )
    print(result.summary())
    if args.plot:
        from ..plotting import plot_routes

        plot_routes(instance, result, args.plot)
        print(f"wrote {args.plot}")
    return cli.EXIT_SOLVED if result.solution is not None else cli.EXIT_NO_SOLUTION


def cmd_results(args: argparse.Namespace) -> int:
    return {
        "import": cmd_import,
        "summary": cmd_summary,
        "export": cmd_export,
        "show": cmd_show,
    }[args.results_command](args)


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "evaluate": cmd_evaluate,
    "results": cmd_results,
}


# -- the table ----------------------------------------------------------------------------------
_SHARE = {"solved", "gap_mean", "gap_max", "excess_mean"}


def _percent(value: float) -> str:
    return f"{round(100 * value, 2) + 0.0:.2f}%"  # + 0.0: a rounded -0.00 prints as 0.00


def _cell(column: str, value) -> str:
    if isinstance(value, float) and math.isnan(value):
        return "-"
    if column in _SHARE:
        return _percent(value) if column != "solved" else f"{100 * value:.0f}%"
    if column == "crossings_mean":
        return f"{value:.1f}"
    if column == "runtime_mean":
        return f"{value:.3g}"
    if isinstance(value, float) and value.is_integer():
        return f"{value:.0f}" if abs(value) < 1e15 else f"{value:g}"
    return str(value)


def format_table(table, keys: list[str]) -> str:
    """The summary as aligned text: the group columns left-aligned, the figures right-aligned,
    shares in percent, the confidence interval as one column ``gap_ci95``."""
    columns = [c for c in table.columns if c not in ("gap_ci_low", "gap_ci_high")]
    at = columns.index("gap_mean") + 1
    header = [*columns[:at], "gap_ci95", *columns[at:]]
    rows = []
    for _, rec in table.iterrows():
        cells = [_cell(c, rec[c]) for c in columns]
        low, high = rec["gap_ci_low"], rec["gap_ci_high"]
        ci = "-" if math.isnan(low) else f"[{_percent(low)}, {_percent(high)}]"
        rows.append([*cells[:at], ci, *cells[at:]])
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]
    lines = []
    for cells in [header, *rows]:
        parts = [
            cell.ljust(w) if k < len(keys) else cell.rjust(w)
            for k, (cell, w) in enumerate(zip(cells, widths, strict=True))
        ]
        lines.append("  ".join(parts).rstrip())
    return "\n".join(lines)
