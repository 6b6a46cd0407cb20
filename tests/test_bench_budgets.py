"""benchmarks/bench_budgets.py: solver specs, and one small run end to end."""

from __future__ import annotations

from helpers import benchmark_script

BB = benchmark_script("bench_budgets")


def test_specs_read_options_as_the_cli_does():
    assert BB.parse_spec("cluster-ls") == ("cluster-ls", {})
    assert BB.parse_spec("cluster-ls:dissolve=false,remove=10") == (
        "cluster-ls",
        {"dissolve": False, "remove": 10},
    )


def test_a_small_run_prints_the_reference_and_each_solver(capsys):
    assert BB.main(["--sites", "40", "--robots", "2", "--budget", "400", "--instances", "2",
                    "--seeds", "2"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "40 sites x 2 robots, budget 400" in out
    rows = [line.split() for line in out.splitlines() if line.startswith("cluster-ls")]
    assert [r[0] for r in rows] == ["cluster-ls:dissolve=false", "cluster-ls"]
    assert rows[0][-1] == "1.00"  # the baseline's ratio
    assert all(float(r[1].rstrip("%")) >= 0 for r in rows)  # nothing below the best found


def test_a_budget_no_plan_fits_is_an_error_not_a_table(capsys):
    assert BB.main(["--sites", "40", "--robots", "2", "--budget", "100", "--instances", "1",
                    "--seeds", "1"]) == 2  # fmt: skip
    captured = capsys.readouterr()
    assert "found no plan" in captured.err and "best found" not in captured.out
