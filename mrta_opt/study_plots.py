"""Plots of a study: solvers compared over a sweep's runs, and the paper's Figs. 2–4.

The sweep functions take the store's runs as a pandas DataFrame, one row per run, with the
columns of :meth:`mrta_opt.study.store.Store.frame` (``instance_hash``, ``solver``, ``options``,
``seed``, ``status``, ``total_cost``, ``runtime_s``, ``gap``, ``excess``, …); each reads only the
columns it needs. :func:`plot_kmeans_variance` and :func:`plot_two_opt_costs` take one
``cluster-2opt`` :class:`~mrta_opt.result.Result`.

Conventions, shared by every plot here:

- A *competitor* is a solver configuration: the solver's name, with the options, time limit or
  uncross flag appended when the frame holds that solver in more than one configuration (e.g.
  ``cluster-ls t=1s`` and ``cluster-ls t=10s``). Seeds are repeats of one competitor.
- Colours are per solver name and the same in every plot (:func:`solver_color`); configurations
  of one solver share its colour and differ in line style and marker.
- Runs without a solution (``total_cost`` NaN) are skipped, and the title says how many; the
  performance profile instead counts them as failures (ratio ∞).

As in :mod:`mrta_opt.plotting`, figures are :class:`matplotlib.figure.Figure` objects (no pyplot),
every function returns its figure and writes it to ``path`` when given, and pandas is imported
only when a function runs.

>>> frame = Store("results.db").frame()                 # doctest: +SKIP
>>> performance_profile(frame, "profile.png")            # doctest: +SKIP
>>> plot_gap_boxplots(frame, "gaps.png", column="excess")  # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter, MaxNLocator, NullFormatter, PercentFormatter

from .errors import InputError
from .plotting import COLOURS, LINE_STYLES, MARKERS, _figure_and_axes, image_format, robot_style
from .plotting import save as _save
from .result import Result

if TYPE_CHECKING:
    import pandas as pd

#: The built-in solvers' colours, fixed so that a solver added later moves none of them.
SOLVER_COLOURS = {
    "cluster-2opt": COLOURS[0],
    "cluster-ls": COLOURS[1],
    "ga": COLOURS[2],
    "greedy": COLOURS[3],
    "milp": COLOURS[4],
    "ortools-routing": COLOURS[5],
    "pyvrp": COLOURS[6],
    "subset-dp": COLOURS[7],
}
#: Colours of other solvers, chosen by a CRC-32 of the name (two such names may share one).
OTHER_COLOURS = (COLOURS[8], COLOURS[9], "#1b9e77", "#d95f02", "#e7298a", "#66a61e", "#a6761d")

#: Axis wording of the columns the plots read.
LABELS = {
    "total_cost": "total cost",
    "runtime_s": "runtime (s)",
    "makespan": "makespan (longest route cost)",
    "load_balance": "load balance",
    "gap": "gap to the best bound",
    "excess": "excess over the best cost",
    "crossings": "route crossings",
}

#: What makes two runs of one solver different competitors (a seed does not).
CONFIG_COLUMNS = ("options", "time_limit", "uncross")

SIZE = (7.0, 4.6)


def solver_color(name: str) -> str:
    """The colour of solver ``name`` in every study plot: fixed for the built-in solvers
    (:data:`SOLVER_COLOURS`), from a CRC-32 of the name for others (stable across runs and
    machines, unlike :func:`hash`)."""
    if name in SOLVER_COLOURS:
        return SOLVER_COLOURS[name]
    return OTHER_COLOURS[zlib.crc32(name.encode()) % len(OTHER_COLOURS)]


def competitors(frame: pd.DataFrame) -> pd.Series:
    """The competitor label of each row: the solver's name, plus what sets its configuration
    apart (options, time limit, uncross) when the frame holds the solver in several."""
    import pandas as pd

    cols = [c for c in CONFIG_COLUMNS if c in frame.columns]
    solvers = frame["solver"].astype(str)
    labels = solvers.copy()
    configs = [_config(row, cols) for row in frame[cols].itertuples(index=False)]
    configs = pd.Series(configs, index=frame.index, dtype=object)
    for solver, rows in configs.groupby(solvers, sort=False):
        distinct = [dict(c) for c in dict.fromkeys(rows)]
        if len(distinct) < 2:
            continue
        names = {k for c in distinct for k in c}
        varying = {k for k in names if len({c.get(k) for c in distinct}) > 1}
        for idx, config in rows.items():
            labels[idx] = f"{solver} {_describe(config, varying)}"
    return labels


def performance_ratios(frame: pd.DataFrame, metric: str = "total_cost") -> pd.DataFrame:
    """The Dolan–Moré performance ratios of every run, the data of :func:`performance_profile`.

    A *problem* is one ``instance_hash`` (the problem as solved). Its reference is the least
    ``metric`` any run on it reached; a run's ratio is its ``metric`` over the reference, ∞ for
    a run without a solution (also for ``metric="runtime_s"``: a fast failure is no success).
    A competitor run with several seeds on a problem has one row per seed, each with weight
    ``1 / seeds``, so every problem counts once per competitor and the profile is the expected
    fraction over seeds. A competitor not run on a problem at all gets one row with ``status``
    ``"not run"`` and ratio ∞.

    Returns one row per run, sorted by problem, solver and seed, with columns ``problem``,
    ``instance``, ``solver`` (the competitor label, :func:`competitors`), ``seed``, ``status``,
    ``value``, ``reference``, ``ratio`` and ``weight``.
    """
    import pandas as pd

    frame = _checked(frame, ["instance_hash", "solver", "total_cost", metric], "profile")
    value = frame[metric].where(frame["total_cost"].notna())
    if (value < 0).any():
        raise InputError(f"profile: metric {metric!r} has negative values; ratios need >= 0")
    runs = pd.DataFrame(
        {
            "problem": frame["instance_hash"].astype(str),
            "instance": frame["instance"] if "instance" in frame else frame["instance_hash"],
            "solver": competitors(frame),
            "seed": frame["seed"] if "seed" in frame else np.nan,
            "status": frame["status"] if "status" in frame else "",
            "value": value.where(np.isfinite(value)),
        }
    )
    problems = runs.drop_duplicates("problem")[["problem", "instance"]]
    every = pd.MultiIndex.from_product([problems["problem"], sorted(runs["solver"].unique())])
    missing = every.difference(pd.MultiIndex.from_frame(runs[["problem", "solver"]]))
    if len(missing):
        absent = pd.DataFrame(list(missing), columns=["problem", "solver"])
        absent = absent.merge(problems, on="problem")
        absent["status"], absent["seed"], absent["value"] = "not run", np.nan, np.nan
        runs = pd.concat([runs, absent[runs.columns]], ignore_index=True)
    runs["reference"] = runs.groupby("problem")["value"].transform("min")
    ref, val = runs["reference"], runs["value"]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(ref > 0, val / ref, np.where(val == 0, 1.0, np.inf))
    runs["ratio"] = np.where(val.notna(), ratio, np.inf)  # a failure, or no solution anywhere
    runs["weight"] = 1.0 / runs.groupby(["problem", "solver"])["problem"].transform("size")
    runs = runs.sort_values(["problem", "solver", "seed"], kind="stable", ignore_index=True)
    return runs[
        ["problem", "instance", "solver", "seed", "status", "value", "reference", "ratio", "weight"]
    ]


def performance_fractions(ratios: pd.DataFrame, taus: Sequence[float]) -> pd.DataFrame:
    """ρ_s(τ): the (seed-weighted) fraction of problems on which competitor ``s`` has a ratio
    ``≤ τ``, from :func:`performance_ratios`; one row per τ, one column per competitor."""
    import pandas as pd

    taus = np.asarray(taus, dtype=float)
    n_problems = ratios["problem"].nunique()
    out = {}
    for solver, runs in ratios.groupby("solver", sort=True):
        ratio = runs["ratio"].to_numpy()
        hit = (ratio[None, :] <= taus[:, None]) & np.isfinite(ratio)[None, :]  # ∞ ≤ ∞ no success
        out[solver] = (hit * runs["weight"].to_numpy()[None, :]).sum(axis=1) / n_problems
    return pd.DataFrame(out, index=pd.Index(taus, name="tau"))


def performance_profile(
    frame: pd.DataFrame,
    path: str | Path | None = None,
    *,
    metric: str = "total_cost",
    scale: str = "auto",
    tau_max: float | None = None,
    ax=None,
) -> Figure:
    """The Dolan–Moré performance profile of the competitors of a sweep.

    One step curve per competitor: ρ(τ), the fraction of problems on which its ratio (see
    :func:`performance_ratios`) is at most τ. ρ(1) is how often it was best, the plateau on the
    right how often it found a solution. ``scale`` is ``"log2"``, ``"linear"`` or ``"auto"``
    (log2 when some ratio exceeds 4); ``tau_max`` ends the axis (default just past the largest
    finite ratio). The legend gives each competitor's best and solved fractions.
    """
    if scale not in ("auto", "log2", "linear"):
        raise InputError(f"profile: scale must be 'auto', 'log2' or 'linear', got {scale!r}")
    _check_path(path)
    ratios = performance_ratios(frame, metric)
    finite = ratios["ratio"][np.isfinite(ratios["ratio"])]
    top = float(finite.max()) if len(finite) else 1.0
    log2 = scale == "log2" or (scale == "auto" and top > 4)
    if tau_max is None:
        tau_max = max(top * (1.25 if log2 else 1.05), 2.0 if log2 else 1.05)
    fig, ax = _figure_and_axes(ax, SIZE)
    styles = _styles(_solver_of(frame))
    for solver, runs in ratios.groupby("solver", sort=True):
        steps = np.unique(np.r_[1.0, runs["ratio"][np.isfinite(runs["ratio"])]])
        steps = steps[steps <= tau_max]
        rho = performance_fractions(runs, steps)[solver].to_numpy()
        best, solved = performance_fractions(runs, [1.0, math.inf])[solver]
        ax.step(
            np.r_[steps, tau_max],
            np.r_[rho, rho[-1]],
            where="post",
            lw=1.8,
            color=styles[solver]["color"],
            ls=styles[solver]["linestyle"],
            label=f"{solver}: best {best:.0%}, solved {solved:.0%}",
        )
    if log2:
        ax.set_xscale("log", base=2)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlim(1.0, tau_max)
    ax.set_ylim(-0.02, 1.02)
    ax.yaxis.set_major_formatter(PercentFormatter(1.0))
    what = LABELS.get(metric, metric)
    ax.set_xlabel(f"τ: {_unitless(what)} / best on the problem" + (" (log2 scale)" * log2))
    ax.set_ylabel("problems with ratio ≤ τ")
    n_problems = ratios["problem"].nunique()
    failed = int((ratios["status"] != "not run").sum() - np.isfinite(ratios["value"]).sum())
    not_run = int((ratios["status"] == "not run").sum())
    notes = [
        f"{failed} run{_s(failed)} without a solution counted as r = ∞" if failed else "",
        f"{not_run} solver–problem pair{_s(not_run)} not run (r = ∞)" if not_run else "",
    ]
    _title(
        ax,
        f"Performance profile, {_unitless(what)}: {n_problems} problem{_s(n_problems)}, "
        f"{ratios['solver'].nunique()} solvers",
        notes,
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _done(fig, path)


def plot_kmeans_variance(result: Result, path: str | Path | None = None, *, ax=None) -> Figure:
    """The paper's Fig. 2: the K-means within-cluster sum of squares (inertia) per iteration,
    from ``result.trace["kmeans_inertia"]`` of a ``cluster-2opt`` run.

    With ``n_init > 1`` the trace holds each initialisation's iterations one after another; a
    rise in inertia marks the start of the next, and each is drawn as its own curve (the kept
    clustering, the lowest, solid).
    """
    inertia = np.asarray(result.trace.get("kmeans_inertia") or [], dtype=float)
    if inertia.size == 0:
        raise InputError(
            f"plot: the {result.solver or 'given'} run has no K-means trace "
            "(trace['kmeans_inertia']; solver cluster-2opt records it)"
        )
    _check_path(path)
    fig, ax = _figure_and_axes(ax, SIZE)
    starts = np.flatnonzero(np.diff(inertia) > 0) + 1
    runs = np.split(inertia, starts)
    kept = int(np.argmin([r[-1] for r in runs]))
    for i, run in enumerate(runs):
        label = f"{len(run)} iteration{_s(len(run))}, final {run[-1]:.1f}"
        if len(runs) > 1:
            label = f"init {i + 1}: {label}" + (" (kept)" if i == kept else "")
        ax.plot(
            np.arange(1, len(run) + 1),
            run,
            marker="o",
            ms=4,
            lw=1.8 if i == kept else 1.0,
            ls="-" if i == kept else "--",
            color=COLOURS[i % len(COLOURS)],
            label=label,
        )
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("K-means iteration")
    ax.set_ylabel("within-cluster sum of squares (distance²)")
    n_clusters = len(_two_opt_series(result))
    clusters = f", {n_clusters} clusters" if n_clusters else ""
    _title(ax, f"{_run_name(result)}: K-means within-cluster variance{clusters}", [])
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return _done(fig, path)


def plot_two_opt_costs(result: Result, path: str | Path | None = None, *, ax=None) -> Figure:
    """The paper's Fig. 3: each cluster's route cost after each 2-opt improvement, from
    ``result.trace["two_opt_cost_{k}"]`` of a ``cluster-2opt`` run (point 0 is the
    nearest-neighbour route).

    Cluster ``k`` is drawn in robot ``k``'s style (:func:`mrta_opt.plotting.robot_style`); it is
    robot ``k``'s route when the budgets are all equal and no budget repair moved a site. When
    the final total differs from the traces' (a repair), the title says so.
    """
    series = _two_opt_series(result)
    if not series:
        raise InputError(
            f"plot: the {result.solver or 'given'} run has no 2-opt trace "
            "(trace['two_opt_cost_<k>']; solver cluster-2opt records it)"
        )
    _check_path(path)
    fig, ax = _figure_and_axes(ax, SIZE)
    for k, costs in series.items():
        style = robot_style(k)
        moves = len(costs) - 1
        ax.plot(
            np.arange(len(costs)),
            costs,
            color=style["color"],
            ls=style["linestyle"],
            marker=style["marker"],
            ms=4,
            lw=1.6,
            label=f"cluster {k}: {costs[0]:.1f} → {costs[-1]:.1f} ({moves} move{_s(moves)})",
        )
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("2-opt improvement (0 = nearest-neighbour route)")
    ax.set_ylabel("route cost")
    total = sum(c[-1] for c in series.values())
    notes = []
    if result.total_cost is not None and not math.isclose(total, result.total_cost, rel_tol=1e-9):
        notes.append(f"final total {result.total_cost:.1f} after the budget repair")
    _title(ax, f"{_run_name(result)}: route cost per 2-opt improvement, total {total:.1f}", notes)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    return _done(fig, path)


#: Least distance between two labelled sizes on a log axis, in decades (about 17%).
MIN_TICK_GAP = 0.07


def plot_runtime_vs_sites(
    frame: pd.DataFrame,
    path: str | Path | None = None,
    *,
    band: str | None = "range",
    by_robots: bool = False,
    ax=None,
) -> Figure:
    """The paper's Fig. 4: runtime against the number of sites, per competitor, log–log.

    Each point is the mean ``runtime_s`` over the runs (instances and seeds) of that size;
    ``band`` shades their ``"range"`` (min–max), a 95% ``"ci"`` of the mean (normal
    approximation) or nothing (``None``). Runs without a solution are kept (their time was
    spent) and counted in the title. ``by_robots`` draws one line style per ``n_robots``.
    """
    if band not in ("range", "ci", None):
        raise InputError(f"plot: band must be 'range', 'ci' or None, got {band!r}")
    _check_path(path)
    need = ["solver", "n_sites", "runtime_s", "total_cost"] + ["n_robots"] * by_robots
    frame = _checked(frame, need, "plot")
    ok = frame["runtime_s"] > 0  # a log axis; NaN is not > 0
    runs = frame[ok].assign(label=competitors(frame)[ok])
    if runs.empty:
        raise InputError("plot: no run with a positive runtime to plot")
    fig, ax = _figure_and_axes(ax, SIZE)
    styles = _styles(_solver_of(frame))
    fleets = sorted(runs["n_robots"].unique()) if by_robots else [None]
    keys = ["label", "n_robots"] if by_robots else ["label"]
    for key, group in runs.groupby(keys, sort=True):
        label, fleet = key[0], key[1] if by_robots else None
        style = dict(styles[label])
        if by_robots:
            style["linestyle"] = LINE_STYLES[fleets.index(fleet) % len(LINE_STYLES)]
        stats = group.groupby("n_sites")["runtime_s"].agg(["mean", "min", "max", "std", "count"])
        n = stats.index.to_numpy(dtype=float)
        mean = stats["mean"].to_numpy()
        ax.plot(
            n,
            mean,
            color=style["color"],
            ls=style["linestyle"],
            marker=style["marker"],
            ms=4,
            lw=1.6,
            label=label if fleet is None or fleet == fleets[0] else None,
        )
        if band == "range":
            lo, hi = stats["min"].to_numpy(), stats["max"].to_numpy()
        elif band == "ci":
            half = 1.96 * stats["std"].fillna(0.0).to_numpy() / np.sqrt(stats["count"].to_numpy())
            lo, hi = np.maximum(mean - half, stats["min"].to_numpy()), mean + half
        if band is not None and len(n) > 1:
            ax.fill_between(n, lo, hi, color=style["color"], alpha=0.15, lw=0)
    ax.set_xscale("log")
    ax.set_yscale("log")
    sizes = np.unique(runs["n_sites"].to_numpy(dtype=float))
    if len(sizes) <= 12:
        ticks = [sizes[0]]  # every size, unless its label would touch the previous one's
        for x in sizes[1:]:
            if math.log10(x / ticks[-1]) >= MIN_TICK_GAP:
                ticks.append(x)
        ax.set_xticks(ticks)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("number of sites (log scale)")
    ax.set_ylabel("runtime (s, log scale)")
    unsolved = int(runs["total_cost"].isna().sum())
    skipped = int((~ok).sum())
    what = {"range": ", band min–max", "ci": ", band 95% CI of the mean", None: ""}[band]
    notes = [
        f"incl. {unsolved} run{_s(unsolved)} without a solution" if unsolved else "",
        f"{skipped} run{_s(skipped)} without a runtime skipped" if skipped else "",
    ]
    _title(ax, f"Runtime vs number of sites: mean over {len(runs)} runs{what}", notes)
    ax.grid(True, which="major", alpha=0.3)
    legend = ax.legend(fontsize=8, loc="upper left", title="solver", title_fontsize=8)
    if by_robots and len(fleets) > 1:
        ax.add_artist(legend)
        handles = [
            Line2D([], [], color="0.3", ls=LINE_STYLES[i % len(LINE_STYLES)])
            for i in range(len(fleets))
        ]
        ax.legend(
            handles,
            [f"{m:g} robots" for m in fleets],
            fontsize=8,
            loc="lower right",
            title="fleet",
            title_fontsize=8,
        )
    return _done(fig, path)


def plot_gap_boxplots(
    frame: pd.DataFrame, path: str | Path | None = None, *, column: str = "gap", ax=None
) -> Figure:
    """Boxplots of each competitor's ``gap`` (to the best proven bound) or ``excess`` (over the
    best known cost), in percent. Runs without a solution, or without a bound for ``gap``, are
    skipped; the box labels give each competitor's run count."""
    if column not in ("gap", "excess"):
        raise InputError(f"plot: column must be 'gap' or 'excess', got {column!r}")
    _check_path(path)
    frame = _checked(frame, ["solver", "total_cost", column], "plot")
    kept, notes = _with_values(frame, [column])
    fig, ax = _figure_and_axes(ax, SIZE)
    styles = _styles(_solver_of(frame))
    groups = [(label, g[column].to_numpy()) for label, g in kept.groupby("label", sort=True)]
    boxes = ax.boxplot(
        [values for _, values in groups],
        tick_labels=[f"{label}\n(n={len(v)})" for label, v in groups],
        patch_artist=True,
        widths=0.6,
        medianprops={"color": "black", "lw": 1.5},
        flierprops={"marker": ".", "ms": 4, "alpha": 0.6},
    )
    for patch, (label, _) in zip(boxes["boxes"], groups, strict=True):
        patch.set_facecolor(styles[label]["color"])
        patch.set_alpha(0.55)
    ax.yaxis.set_major_formatter(PercentFormatter(1.0))
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    if len(groups) > 5:
        for tick in ax.get_xticklabels():
            tick.set_rotation(30)
            tick.set_ha("right")
    ax.set_xlabel("solver")
    ax.set_ylabel(f"{LABELS[column]} (%)")
    what = "(cost − best bound) / cost" if column == "gap" else "(cost − best cost) / best cost"
    _title(ax, f"{LABELS[column].capitalize()}, {what}, per solver", notes)
    ax.grid(True, axis="y", alpha=0.3)
    return _done(fig, path)


def plot_gap_vs_runtime(
    frame: pd.DataFrame, path: str | Path | None = None, *, column: str = "gap", ax=None
) -> Figure:
    """Each run's gap (or ``column="excess"``) against its runtime (log scale), one colour per
    competitor. Runs without a solution, a bound (for ``gap``) or a runtime are skipped."""
    if column not in ("gap", "excess"):
        raise InputError(f"plot: column must be 'gap' or 'excess', got {column!r}")
    _check_path(path)
    frame = _checked(frame, ["solver", "total_cost", "runtime_s", column], "plot")
    kept, notes = _with_values(frame, [column, "runtime_s"], positive=["runtime_s"])
    fig, ax = _figure_and_axes(ax, SIZE)
    styles = _styles(_solver_of(frame))
    for label, group in kept.groupby("label", sort=True):
        ax.scatter(
            group["runtime_s"],
            group[column],
            s=22,
            alpha=0.7,
            color=styles[label]["color"],
            marker=styles[label]["marker"],
            label=f"{label} ({len(group)})",
        )
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
    ax.yaxis.set_major_formatter(PercentFormatter(1.0))
    ax.set_xlabel("runtime (s, log scale)")
    ax.set_ylabel(f"{LABELS[column]} (%)")
    _title(ax, f"{LABELS[column].capitalize()} vs runtime: {len(kept)} runs", notes)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best", title="solver (runs)", title_fontsize=8)
    return _done(fig, path)


def plot_crossings_vs_gap(
    frame: pd.DataFrame,
    path: str | Path | None = None,
    *,
    column: str = "gap",
    jitter: float = 0.15,
    ax=None,
) -> Figure:
    """Each run's route crossings against its gap (or ``column="excess"``), one colour per
    competitor. Crossings are whole numbers: each point moves up or down by at most ``jitter``
    (a fixed random draw, the same every call) so that equal counts stay visible. Runs without
    a solution, a bound (for ``gap``) or a crossing count are skipped."""
    if column not in ("gap", "excess"):
        raise InputError(f"plot: column must be 'gap' or 'excess', got {column!r}")
    _check_path(path)
    frame = _checked(frame, ["solver", "total_cost", "crossings", column], "plot")
    kept, notes = _with_values(frame, [column, "crossings"])
    fig, ax = _figure_and_axes(ax, SIZE)
    styles = _styles(_solver_of(frame))
    rng = np.random.default_rng(0)
    shift = rng.uniform(-jitter, jitter, len(kept))
    kept = kept.assign(shifted=kept["crossings"].to_numpy() + shift)
    for label, group in kept.groupby("label", sort=True):
        ax.scatter(
            group[column],
            group["shifted"],
            s=22,
            alpha=0.6,
            color=styles[label]["color"],
            marker=styles[label]["marker"],
            label=f"{label} ({len(group)})",
        )
    ax.xaxis.set_major_formatter(PercentFormatter(1.0))
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(f"{LABELS[column]} (%)")
    ax.set_ylabel("route crossings (count)")
    if jitter:
        notes.append(f"crossings jittered by up to ±{jitter:g}")
    _title(ax, f"Crossings vs {LABELS[column]}: {len(kept)} runs", notes)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best", title="solver (runs)", title_fontsize=8)
    return _done(fig, path)


def pareto_front(frame: pd.DataFrame) -> pd.DataFrame:
    """The runs not dominated in (``total_cost``, ``makespan``), both minimised, sorted by cost.

    A run is dominated when another is no worse in both and better in one. Runs with an equal
    cost and makespan are one point: the one with the smallest ``budget`` stays (that budget
    suffices), the first in the frame among equal budgets. Runs without a cost or makespan are
    ignored. Returns the front's rows as they are in ``frame`` (same index and columns).
    """
    frame = _checked(frame, ["total_cost", "makespan", "budget"], "pareto")
    solved = frame[np.isfinite(frame["total_cost"]) & np.isfinite(frame["makespan"])]
    order = solved.sort_values(["total_cost", "makespan", "budget"], kind="stable")
    keep, lowest = [], math.inf
    for idx, makespan in zip(order.index, order["makespan"], strict=True):
        if makespan < lowest:  # else a cheaper-or-equal run has a makespan at most this one's
            keep.append(idx)
            lowest = makespan
    return order.loc[keep]


def plot_pareto(frame: pd.DataFrame, path: str | Path | None = None, *, ax=None) -> Figure:
    """The cost–makespan trade-off of one problem solved under several budgets B.

    Every run is a faint point in its solver's colour; the non-dominated runs
    (:func:`pareto_front`) are joined by the front's staircase (the edge of the region they
    dominate) and labelled with their B (and solver, when there are several). The rows should
    be one base instance: they must share ``n_sites`` and ``n_robots``.
    """
    _check_path(path)
    frame = _checked(frame, ["solver", "total_cost", "makespan", "budget"], "pareto")
    sizes = [c for c in ("n_sites", "n_robots") if c in frame.columns]
    if sizes and len(frame[sizes].drop_duplicates()) > 1:
        found = ", ".join(f"{s}/{m}" for s, m in frame[sizes].drop_duplicates().to_numpy()[:4])
        raise InputError(
            f"pareto: rows of several problem sizes (sites/robots {found}): "
            "pass the runs of one base instance"
        )
    front = pareto_front(frame)
    if front.empty:
        raise InputError("pareto: no run with a cost and a makespan to plot")
    kept, notes = _with_values(frame, ["total_cost", "makespan"])
    fig, ax = _figure_and_axes(ax, SIZE)
    styles = _styles(_solver_of(frame))
    for label, group in kept.groupby("label", sort=True):
        ax.scatter(
            group["total_cost"],
            group["makespan"],
            s=24,
            alpha=0.35,
            color=styles[label]["color"],
            marker=styles[label]["marker"],
            label=f"{label} ({len(group)} runs)",
        )
    ax.step(
        front["total_cost"],
        front["makespan"],
        where="post",
        color="black",
        lw=1.4,
        marker="o",
        ms=5,
        mfc="none",
        label=f"Pareto front ({len(front)} point{_s(len(front))})",
    )
    several = kept["label"].nunique() > 1
    labels = kept["label"].reindex(front.index)
    for idx, cost, makespan, budget in front[["total_cost", "makespan", "budget"]].itertuples():
        text = "B=∞" if not np.isfinite(budget) else f"B={budget:g}"
        if several:
            text += f" ({labels[idx]})"
        ax.annotate(
            text,
            (cost, makespan),
            xytext=(5, 4),
            textcoords="offset points",
            fontsize=7,
        )
    ax.set_xlabel("total cost (sum of route costs)")
    ax.set_ylabel(LABELS["makespan"])
    name = ""
    if "instance" in frame.columns and frame["instance"].nunique() == 1:
        name = f" {frame['instance'].iloc[0]}"
    if sizes:
        name += f" ({frame['n_sites'].iloc[0]:g} sites, {frame['n_robots'].iloc[0]:g} robots)"
    budgets = frame["budget"].nunique()
    _title(ax, f"Cost–makespan trade-off{name}: {budgets} budget{_s(budgets)}", notes)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    return _done(fig, path)


# -- helpers ---------------------------------------------------------------------------------

NUMERIC = (
    "n_sites",
    "n_robots",
    "budget",
    "seed",
    "time_limit",
    "total_cost",
    "lower_bound",
    "makespan",
    "load_balance",
    "crossings",
    "runtime_s",
    "best_cost",
    "best_bound",
    "optimum",
    "gap",
    "excess",
)


def _checked(frame: pd.DataFrame, columns: list[str], what: str) -> pd.DataFrame:
    """``frame`` with its numeric columns as floats (nullable integers' NA as NaN), or one-line
    :class:`InputError` when it is empty or lacks a column."""
    import pandas as pd

    if not isinstance(frame, pd.DataFrame):
        raise InputError(f"{what}: expected a DataFrame of runs, got {type(frame).__name__}")
    if frame.empty:
        raise InputError(f"{what}: no runs to plot")
    missing = [c for c in dict.fromkeys(columns) if c not in frame.columns]
    if missing:
        raise InputError(f"{what}: the runs have no column {', '.join(map(repr, missing))}")
    frame = frame.copy()
    for col in NUMERIC:
        if col in frame.columns:
            frame[col] = pd.to_numeric(frame[col], errors="coerce").astype("float64")
    if "budget" in frame.columns:
        frame["budget"] = frame["budget"].fillna(math.inf)  # the store's NULL: unlimited
    return frame


def _with_values(
    frame: pd.DataFrame, columns: list[str], positive: Sequence[str] = ()
) -> tuple[pd.DataFrame, list[str]]:
    """The rows with a solution and finite ``columns`` (``positive`` ones > 0), labelled with
    their competitor, and the title's notes on what was skipped; :class:`InputError` if none."""
    labels = competitors(frame)
    solved = frame["total_cost"].notna()
    ok = solved.copy()
    for col in columns:
        good = np.isfinite(frame[col])
        if col in positive:
            good &= frame[col] > 0
        ok &= good
    unsolved = int((~solved).sum())
    other = int((solved & ~ok).sum())
    lacking = ", ".join(c for c in columns if c != "total_cost")
    notes = [
        f"{unsolved} run{_s(unsolved)} without a solution skipped" if unsolved else "",
        f"{other} without {lacking} skipped" if other else "",
    ]
    if not ok.any():
        raise InputError(f"plot: no run with a solution and {lacking or 'a cost'} to plot")
    return frame[ok].assign(label=labels[ok]), notes


def _solver_of(frame: pd.DataFrame) -> dict[str, str]:
    """Each competitor label's solver name."""
    return dict(zip(competitors(frame), frame["solver"].astype(str), strict=True))


def _styles(solver_of: dict[str, str]) -> dict[str, dict]:
    """Colour (the solver's), line style and marker of each competitor: configurations of one
    solver share the colour and take the next style."""
    styles, seen = {}, {}
    for label in sorted(solver_of):
        solver = solver_of[label]
        i = seen[solver] = seen.get(solver, -1) + 1
        styles[label] = {
            "color": solver_color(solver),
            "linestyle": LINE_STYLES[i % len(LINE_STYLES)],
            "marker": MARKERS[i % len(MARKERS)],
        }
    return styles


def _config(row: tuple, cols: list[str]) -> tuple:
    """A run's configuration as a hashable ``((name, value), ...)``: its options' items and,
    when set, ``t`` (time limit) and ``uncross``."""
    values = dict(zip(cols, row, strict=True))
    items = {}
    options = values.get("options")
    if isinstance(options, str) and options.strip():
        try:
            parsed = json.loads(options)
        except ValueError:
            parsed = {"options": options}
        items.update(parsed if isinstance(parsed, dict) else {"options": parsed})
    elif isinstance(options, dict):
        items.update(options)
    limit = values.get("time_limit")
    if limit is not None and not (isinstance(limit, float) and math.isnan(limit)):
        items["t"] = float(limit)
    if values.get("uncross") not in (None, 0, False) and not _isnan(values.get("uncross")):
        items["uncross"] = True
    return tuple(sorted((str(k), json.dumps(v, sort_keys=True)) for k, v in items.items()))


def _describe(config: tuple, keys: set[str]) -> str:
    parts = []
    for name, value in config:
        if name not in keys:
            continue
        if name == "t":
            parts.append(f"t={json.loads(value):g}s")
        elif name == "uncross":
            parts.append("uncross")
        else:
            parts.append(f"{name}={json.loads(value)}")
    if "t" in keys and "t" not in dict(config):
        parts.append("no time limit")
    return " ".join(parts) or "default"  # e.g. {} beside {"moves": 2}


def _isnan(x) -> bool:
    return isinstance(x, float) and math.isnan(x)


def _two_opt_series(result: Result) -> dict[int, list[float]]:
    prefix = "two_opt_cost_"
    series = {
        int(key[len(prefix) :]): [float(v) for v in values]
        for key, values in result.trace.items()
        if key.startswith(prefix) and key[len(prefix) :].isdigit() and len(values)
    }
    return dict(sorted(series.items()))


def _run_name(result: Result) -> str:
    seed = "" if result.seed is None else f" (seed {result.seed})"
    return f"{result.solver or 'run'}{seed}"


def _unitless(label: str) -> str:
    return label.split(" (")[0]


def _s(n: int) -> str:
    return "s" * (n != 1)


def _title(ax, head: str, notes: Sequence[str]) -> None:
    notes = [n for n in notes if n]
    ax.set_title(head + ("\n" + "; ".join(notes) if notes else ""), fontsize=10)


def _check_path(path: str | Path | None) -> None:
    if path is not None:
        image_format(path)  # refuse a bad extension before drawing


def _done(fig: Figure, path: str | Path | None) -> Figure:
    if path is not None:
        _save(fig, path)
    return fig
