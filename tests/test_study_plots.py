"""Study plots: performance ratios and the Pareto front on hand-checked data, every plot's
artists, files and empty input, and the paper's Figs. 2 and 3 from a real cluster-2opt run."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from helpers import INSTANCES
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure

import mrta_opt
from mrta_opt import study_plots as sp
from mrta_opt.errors import InputError

NAN = math.nan
PNG = b"\x89PNG\r\n\x1a\n"


def runs(rows: list[dict]) -> pd.DataFrame:
    """A store-like frame from short rows (``p``: problem, ``s``: solver, ``c``: cost, …), with
    the derived columns computed as the store's query layer does."""
    out = []
    for r in rows:
        cost = r.get("c", NAN)
        out.append(
            {
                "instance": r.get("name", r["p"]),
                "instance_hash": r["p"],
                "n_sites": r.get("n", 20),
                "n_robots": r.get("m", 3),
                "budget": float(r.get("B", math.inf)),
                "solver": r["s"],
                "options": r.get("opt", "{}"),
                "seed": r.get("seed", 0),
                "time_limit": r.get("t", NAN),
                "status": r.get("status", "feasible" if cost == cost else "no_solution"),
                "total_cost": cost,
                "lower_bound": r.get("lb", NAN),
                "makespan": r.get("ms", NAN if cost != cost else cost / 2),
                "load_balance": NAN,
                "crossings": r.get("x", pd.NA if cost != cost else 0),
                "runtime_s": r.get("rt", 0.1),
            }
        )
    frame = pd.DataFrame(out)
    frame["crossings"] = frame["crossings"].astype("Int64")  # as the store gives it
    by = frame.groupby("instance_hash")
    frame["best_cost"] = by["total_cost"].transform("min")
    frame["best_bound"] = by["lower_bound"].transform("max")
    frame["optimum"] = NAN
    cost = frame["total_cost"]
    frame["gap"] = (cost - frame["best_bound"]) / cost
    frame["excess"] = (cost - frame["best_cost"]) / frame["best_cost"]
    return frame


def sweep() -> pd.DataFrame:
    """A small synthetic sweep: four solvers (one with three seeds, one failing on the large
    instances), four sizes, two instances per size, two fleets."""
    rng = np.random.default_rng(1)
    rows = []
    for n in (10, 20, 50, 100):
        for i in range(2):
            m = 2 if i == 0 else 4
            p = f"u{n}-{i}"
            base = 10.0 * n**0.5 * (1 + 0.1 * i)
            bound = 0.95 * base
            rows.append({"p": p, "n": n, "m": m, "s": "greedy", "c": 1.3 * base, "rt": 1e-4 * n})
            rows.append(
                {"p": p, "n": n, "m": m, "s": "cluster-2opt", "c": 1.1 * base, "rt": 2e-3 * n}
            )
            for seed in range(3):
                rows.append(
                    {
                        "p": p,
                        "n": n,
                        "m": m,
                        "s": "cluster-ls",
                        "seed": seed,
                        "t": 1.0,
                        "c": base * (1 + rng.uniform(0, 0.05)),
                        "rt": 1.0,
                        "x": int(rng.integers(0, 4)),
                    }
                )
            solved = n <= 20
            rows.append(
                {
                    "p": p,
                    "n": n,
                    "m": m,
                    "s": "milp",
                    "t": 10.0,
                    "c": bound if solved else NAN,
                    "lb": bound if solved else 0.5 * base,
                    "status": "optimal" if solved else "time_limit",
                    "rt": 0.05 * n if solved else 10.0,
                }
            )
    return runs(rows)


# -- performance profile -----------------------------------------------------------------------


def hand_profile() -> pd.DataFrame:
    """Three problems. p1: A 10, B seeds 12 and 8, C 9 (best 8). p2: A 20, B 20 and 25, C no
    solution (best 20). p3: A 30, B 45 and 15, C not run (best 15)."""
    return runs(
        [
            {"p": "p1", "s": "A", "c": 10, "rt": 1.0},
            {"p": "p1", "s": "B", "seed": 0, "c": 12, "rt": 2.0},
            {"p": "p1", "s": "B", "seed": 1, "c": 8, "rt": 4.0},
            {"p": "p1", "s": "C", "c": 9, "rt": 0.5},
            {"p": "p2", "s": "A", "c": 20, "rt": 1.0},
            {"p": "p2", "s": "B", "seed": 0, "c": 20, "rt": 1.0},
            {"p": "p2", "s": "B", "seed": 1, "c": 25, "rt": 3.0},
            {"p": "p2", "s": "C", "rt": 0.1},  # failed fast: no solution
            {"p": "p3", "s": "A", "c": 30, "rt": 1.0},
            {"p": "p3", "s": "B", "seed": 0, "c": 45, "rt": 1.0},
            {"p": "p3", "s": "B", "seed": 1, "c": 15, "rt": 1.0},
        ]
    )


def test_performance_ratios_by_hand():
    ratios = sp.performance_ratios(hand_profile())
    got = {(r.problem, r.solver, r.seed): (r.ratio, r.weight) for r in ratios.itertuples()}
    inf = math.inf
    expected = {
        ("p1", "A", 0): (1.25, 1.0),
        ("p1", "B", 0): (1.5, 0.5),
        ("p1", "B", 1): (1.0, 0.5),
        ("p1", "C", 0): (1.125, 1.0),
        ("p2", "A", 0): (1.0, 1.0),
        ("p2", "B", 0): (1.0, 0.5),
        ("p2", "B", 1): (1.25, 0.5),
        ("p2", "C", 0): (inf, 1.0),
        ("p3", "A", 0): (2.0, 1.0),
        ("p3", "B", 0): (3.0, 0.5),
        ("p3", "B", 1): (1.0, 0.5),
    }
    not_run = ratios[ratios["status"] == "not run"]
    assert list(zip(not_run["problem"], not_run["solver"], strict=True)) == [("p3", "C")]
    assert not_run["ratio"].iloc[0] == inf and np.isnan(not_run["seed"].iloc[0])
    got = {k: v for k, v in got.items() if not (isinstance(k[2], float) and np.isnan(k[2]))}
    assert got == expected  # binary fractions: exact
    assert ratios.groupby("problem")["reference"].first().to_dict() == {
        "p1": 8.0,
        "p2": 20.0,
        "p3": 15.0,
    }
    rho = sp.performance_fractions(ratios, [1.0, 1.25, 1.5, 2.0, 3.0, math.inf])
    assert rho["A"].tolist() == pytest.approx([1 / 3, 2 / 3, 2 / 3, 1, 1, 1])
    assert rho["B"].tolist() == pytest.approx([1 / 2, 2 / 3, 5 / 6, 5 / 6, 1, 1])
    assert rho["C"].tolist() == pytest.approx([0, 1 / 3, 1 / 3, 1 / 3, 1 / 3, 1 / 3])


def test_runtime_ratios_count_a_fast_failure_as_infinite():
    ratios = sp.performance_ratios(hand_profile(), "runtime_s")
    by = ratios.set_index(["problem", "solver", "seed"])["ratio"]
    assert by["p2", "C", 0] == math.inf  # the fastest run on p2, but it found nothing
    assert by["p2", "A", 0] == by["p2", "B", 0] == 1.0
    assert by["p1", "C", 0] == 1.0 and by["p1", "B", 1] == 8.0


def test_zero_reference_and_problems_nobody_solved():
    frame = runs(
        [
            {"p": "p1", "s": "A", "c": 0.0},
            {"p": "p1", "s": "B", "c": 0.0},
            {"p": "p2", "s": "A"},
            {"p": "p2", "s": "B"},
        ]
    )
    ratios = sp.performance_ratios(frame)
    assert ratios["ratio"].tolist() == [1.0, 1.0, math.inf, math.inf]
    assert sp.performance_fractions(ratios, [1.0]).iloc[0].tolist() == [0.5, 0.5]


def test_configurations_of_one_solver_are_separate_competitors():
    frame = runs(
        [
            {"p": "p1", "s": "ls", "t": 1.0, "c": 10},
            {"p": "p1", "s": "ls", "t": 10.0, "c": 9},
            {"p": "p1", "s": "ls", "t": 10.0, "c": 9, "opt": '{"moves":2}'},
            {"p": "p1", "s": "ls", "c": 11},
            {"p": "p1", "s": "greedy", "c": 12},
            {"p": "p1", "s": "ga", "c": 12, "opt": '{"pop":10}'},
            {"p": "p1", "s": "ga", "c": 12},
        ]
    )
    assert sp.competitors(frame).tolist() == [
        "ls t=1s",
        "ls t=10s",
        "ls moves=2 t=10s",
        "ls no time limit",
        "greedy",
        "ga pop=10",
        "ga default",
    ]


def test_performance_profile_draws_one_step_curve_per_solver(tmp_path):
    out = tmp_path / "profile.png"
    fig = sp.performance_profile(sweep(), out)
    (ax,) = fig.axes
    assert isinstance(fig, Figure) and len(ax.lines) == 4
    labels = [ln.get_label() for ln in ax.lines]
    assert labels[2].startswith("greedy: best 0%") and "milp: best 50%, solved 50%" in labels
    assert "4 runs without a solution counted as r = ∞" in ax.get_title()
    colours = {ln.get_label().split(":")[0]: ln.get_color() for ln in ax.lines}
    assert colours["milp"] == sp.solver_color("milp")
    assert out.read_bytes()[:8] == PNG
    rt = sp.performance_profile(sweep(), metric="runtime_s", scale="log2")
    assert rt.axes[0].get_xscale() == "log" and "runtime" in rt.axes[0].get_xlabel()


# -- Pareto front ------------------------------------------------------------------------------


def hand_pareto() -> pd.DataFrame:
    rows = [
        ("a", 100, 50, 200),
        ("b", 110, 40, 150),
        ("c", 110, 45, 160),  # b's cost, larger makespan: dominated
        ("d", 120, 40, 140),  # b's makespan, larger cost: dominated
        ("e", 100, 50, 180),  # a's point with a smaller budget: stands for both
        ("f", NAN, NAN, 100),  # no solution
        ("g", 130, 30, 120),
        ("h", 90, 70, 300),
        ("i", 95, NAN, 250),  # a cost but no makespan
        ("j", 140, 30, 110),  # g's makespan, larger cost: dominated
    ]
    cells = [
        {"p": f"B{b}", "name": "paper", "s": "ga", "c": c, "ms": ms, "B": b} for _, c, ms, b in rows
    ]
    frame = runs(cells)
    frame.index = [r[0] for r in rows]
    return frame


def test_pareto_front_by_hand():
    front = sp.pareto_front(hand_pareto())
    assert front.index.tolist() == ["h", "e", "b", "g"]
    assert front["total_cost"].tolist() == [90, 100, 110, 130]
    assert front["makespan"].tolist() == [70, 50, 40, 30]
    assert list(front.columns) == list(hand_pareto().columns)


def test_pareto_plot_annotates_each_front_point_with_its_budget(tmp_path):
    out = tmp_path / "pareto.png"
    frame = hand_pareto()
    frame.loc["k"] = frame.loc["b"]
    frame.loc["k", ["solver", "budget"]] = ["milp", math.inf]
    frame.loc["k", ["total_cost", "makespan"]] = [85, 80]
    fig = sp.plot_pareto(frame, out)
    (ax,) = fig.axes
    assert len(ax.collections) == 2 and len(ax.lines) == 1  # a scatter per solver, the front
    texts = [t.get_text() for t in ax.texts]
    assert texts == ["B=∞ (milp)", "B=300 (ga)", "B=180 (ga)", "B=150 (ga)", "B=120 (ga)"]
    assert "1 run without a solution skipped; 1 without makespan skipped" in ax.get_title()
    assert out.read_bytes()[:8] == PNG


def test_pareto_refuses_rows_of_several_sizes():
    frame = hand_pareto()
    frame.loc["a", "n_sites"] = 50
    with pytest.raises(InputError, match="several problem sizes"):
        sp.plot_pareto(frame)


# -- the sweep plots ---------------------------------------------------------------------------


def test_runtime_vs_sites(tmp_path):
    out = tmp_path / "runtime.png"
    fig = sp.plot_runtime_vs_sites(sweep(), out)
    (ax,) = fig.axes
    assert len(ax.lines) == 4 and len(ax.collections) == 4  # a line and a band per solver
    assert ax.get_xscale() == ax.get_yscale() == "log"
    (milp,) = [ln for ln in ax.lines if ln.get_label() == "milp"]
    assert milp.get_ydata().tolist() == pytest.approx([0.5, 1.0, 10.0, 10.0])
    assert "incl. 4 runs without a solution" in ax.get_title()
    assert out.read_bytes()[:8] == PNG
    fig = sp.plot_runtime_vs_sites(sweep(), band="ci", by_robots=True)
    ax = fig.axes[0]
    assert len(ax.lines) == 8 and len({ln.get_linestyle() for ln in ax.lines}) == 2
    assert len(ax.artists) == 1  # the solver legend, kept beside the fleet legend


def test_gap_boxplots(tmp_path):
    out = tmp_path / "gaps.png"
    fig = sp.plot_gap_boxplots(sweep(), out)
    (ax,) = fig.axes
    assert len(ax.patches) == 4
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels == ["cluster-2opt\n(n=8)", "cluster-ls\n(n=24)", "greedy\n(n=8)", "milp\n(n=4)"]
    assert "4 runs without a solution skipped" in ax.get_title() and "(%)" in ax.get_ylabel()
    assert ax.patches[0].get_facecolor()[:3] == pytest.approx(
        tuple(int(sp.solver_color("cluster-2opt")[i : i + 2], 16) / 255 for i in (1, 3, 5))
    )
    assert out.read_bytes()[:8] == PNG
    excess = sp.plot_gap_boxplots(sweep(), column="excess").axes[0]
    assert "excess" in excess.get_ylabel() and len(excess.patches) == 4


def test_gap_vs_runtime(tmp_path):
    out = tmp_path / "gap-runtime.png"
    fig = sp.plot_gap_vs_runtime(sweep(), out)
    (ax,) = fig.axes
    scatters = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert len(scatters) == 4 and sum(len(c.get_offsets()) for c in scatters) == 44
    assert ax.get_xscale() == "log" and out.read_bytes()[:8] == PNG


def test_crossings_vs_gap_skips_runs_without_a_count(tmp_path):
    out = tmp_path / "crossings.png"
    frame = sweep()
    frame.loc[frame["solver"] == "greedy", "crossings"] = pd.NA
    fig = sp.plot_crossings_vs_gap(frame, out)
    (ax,) = fig.axes
    assert len(ax.collections) == 3
    assert "8 without gap, crossings skipped" in ax.get_title()
    ys = np.concatenate([c.get_offsets()[:, 1] for c in ax.collections])
    assert np.abs(ys - np.round(ys)).max() <= 0.15 and out.read_bytes()[:8] == PNG


def test_solver_colours_are_fixed_and_distinct():
    builtin = [sp.solver_color(s) for s in sp.SOLVER_COLOURS]
    assert len(set(builtin)) == len(builtin)
    assert sp.solver_color("my-solver") == sp.solver_color("my-solver") in sp.OTHER_COLOURS
    assert not set(sp.OTHER_COLOURS) & set(builtin)


# -- bad input ---------------------------------------------------------------------------------

SWEEP_PLOTS = [
    sp.performance_profile,
    sp.plot_runtime_vs_sites,
    sp.plot_gap_boxplots,
    sp.plot_gap_vs_runtime,
    sp.plot_crossings_vs_gap,
    sp.plot_pareto,
    sp.pareto_front,
    sp.performance_ratios,
]


@pytest.mark.parametrize("plot", SWEEP_PLOTS, ids=lambda f: f.__name__)
def test_empty_input_is_one_line_input_error(plot):
    with pytest.raises(InputError) as err:
        plot(sweep().iloc[:0])
    assert "no runs" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("plot", SWEEP_PLOTS[1:6], ids=lambda f: f.__name__)
def test_nothing_solved_is_one_line_input_error(plot):
    frame = runs([{"p": "p1", "s": "A"}, {"p": "p1", "s": "B"}])
    with pytest.raises(InputError) as err:
        plot(frame) if plot is not sp.plot_runtime_vs_sites else plot(frame.assign(runtime_s=0))
    assert "\n" not in str(err.value)


def test_missing_column_and_bad_options_are_named():
    with pytest.raises(InputError, match="no column 'makespan'"):
        sp.plot_pareto(sweep().drop(columns="makespan"))
    with pytest.raises(InputError, match="column must be 'gap' or 'excess'"):
        sp.plot_gap_boxplots(sweep(), column="total_cost")
    with pytest.raises(InputError, match=r"\.xyz"):
        sp.plot_gap_boxplots(sweep(), "gaps.xyz")


# -- the paper's Figs. 2 and 3 from a real run ------------------------------------------------


@pytest.fixture(scope="module")
def paper():
    inst = mrta_opt.load_instance(INSTANCES / "paper-s0.vrp")
    return mrta_opt.solve(inst, solver="cluster-2opt", seed=0, bound=None)


def test_kmeans_variance(paper, tmp_path):
    out = tmp_path / "kmeans.png"
    fig = sp.plot_kmeans_variance(paper, out)
    (ax,) = fig.axes
    (line,) = ax.lines
    inertia = paper.trace["kmeans_inertia"]
    assert line.get_ydata().tolist() == inertia and line.get_xdata()[0] == 1
    assert "cluster-2opt (seed 0)" in ax.get_title() and "4 clusters" in ax.get_title()
    assert out.read_bytes()[:8] == PNG


def test_kmeans_restarts_are_separate_curves(paper):
    run = mrta_opt.Result(None, mrta_opt.Status.FEASIBLE, solver="cluster-2opt")
    run.trace["kmeans_inertia"] = [50.0, 30.0, 29.0, 40.0, 25.0, 20.0, 35.0, 33.0]
    ax = sp.plot_kmeans_variance(run).axes[0]
    assert [len(ln.get_ydata()) for ln in ax.lines] == [3, 3, 2]
    assert [ln.get_label().endswith("(kept)") for ln in ax.lines] == [False, True, False]


def test_two_opt_costs(paper, tmp_path):
    out = tmp_path / "two-opt.png"
    fig = sp.plot_two_opt_costs(paper, out)
    (ax,) = fig.axes
    assert len(ax.lines) == 4
    for k, line in enumerate(ax.lines):
        assert line.get_ydata().tolist() == paper.trace[f"two_opt_cost_{k}"]
        assert line.get_color() == mrta_opt.plotting.robot_style(k)["color"]
    total = sum(c[-1] for c in (paper.trace[f"two_opt_cost_{k}"] for k in range(4)))
    assert total == pytest.approx(paper.total_cost) and f"total {total:.1f}" in ax.get_title()
    assert out.read_bytes()[:8] == PNG


def test_result_without_traces_is_one_input_error(paper):
    bare = mrta_opt.Result(paper.solution, paper.status, solver="greedy")
    for plot in (sp.plot_kmeans_variance, sp.plot_two_opt_costs):
        with pytest.raises(InputError, match="greedy run has no") as err:
            plot(bare)
        assert "\n" not in str(err.value)


def test_import_is_light():
    code = "import sys, mrta_opt.study_plots\nassert 'pandas' not in sys.modules\n"
    code += "assert 'matplotlib.pyplot' not in sys.modules\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
