"""The certified LKH-3 min-sum table (``instances/lkh3-minsum/certified.csv``): every proof in it
is consistent with LKH-3's own tours, and the small cases prove again with another backend."""

from __future__ import annotations

import csv
import math

import pytest
from helpers import INSTANCES, benchmark_script

import mrta_opt
from mrta_opt.io.solutions import read_solution
from mrta_opt.result import Status

DIR = INSTANCES / "lkh3-minsum"


def read(name) -> list[dict]:
    with (DIR / name).open() as f:
        return list(csv.DictReader(f))


LKH3 = {
    (r["instance"], int(r["m"])): int(r["value"])
    for r in read("lkh3_minsum_nonempty_tsplib_int.csv")
}
CERTIFIED = read("certified.csv")


def test_every_case_is_certified_once_by_scip():
    cases = [(r["instance"], int(r["m"])) for r in CERTIFIED if r["backend"] == "scip"]
    assert sorted(cases) == sorted(LKH3)


@pytest.mark.parametrize("row", CERTIFIED, ids=lambda r: f"{r['instance']}.{r['m']}.{r['backend']}")
def test_a_row_is_a_consistent_verdict(row):
    lkh = LKH3[row["instance"], int(row["m"])]
    assert int(row["lkh3_value"]) == lkh
    bound = float(row["bound"])
    value = float(row["value"])
    # a bound above a valid plan's cost would be a wrong proof: LKH-3's tour is one
    assert bound <= min(value, lkh) + 1e-6
    assert value == round(value)  # integer distances: every plan's cost is an integer
    if row["status"] == "proven":
        assert value == lkh and math.ceil(bound - 1e-6) >= lkh and float(row["lkh3_gap"]) == 0
    elif row["status"].startswith("improved"):
        assert value < lkh
    else:
        assert row["status"] == "open" and math.ceil(bound - 1e-6) < min(value, lkh)
    assert float(row["time_s"]) <= float(row["time_limit"]) * 1.1 + 5


@pytest.mark.parametrize(("name", "m"), [("eil51", 3), ("berlin52", 5), ("eil76", 20)])
def test_lkh3_tour_and_milp_agree_on_small_cases(name, m):
    # LKH-3's tour is a valid plan at the listed value; milp (HiGHS here, the table used SCIP)
    # proves that value optimal again
    inst = mrta_opt.load_instance(INSTANCES / f"{name}.tsp", robots=m)
    assert read_solution(inst, DIR / f"{name}.{m}.{LKH3[name, m]}.tour").total_cost == LKH3[name, m]
    res = mrta_opt.solve(inst, solver="milp", backend="highs", seed=0, time_limit=120)
    assert res.status is Status.OPTIMAL and res.total_cost == pytest.approx(LKH3[name, m])


def _certify_script():
    return benchmark_script("certify_lkh3")


@pytest.mark.parametrize(
    ("argv", "said"),
    [
        (["--instances", "eil51", "nope"], "--instances: nope not in"),
        (["--robots", "3", "4"], "--robots: 4 not in"),
    ],
)
def test_certify_refuses_a_case_the_benchmark_does_not_have(tmp_path, argv, said):
    out = tmp_path / "c.csv"
    with pytest.raises(SystemExit, match=said):
        _certify_script().main([*argv, "--out", str(out)])
    assert not out.exists()


def test_certify_writes_a_resumable_row(tmp_path, capsys):
    out = tmp_path / "c.csv"
    script = _certify_script()
    assert script.main(["--instances", "eil51", "--robots", "3", "--out", str(out)]) == 0
    (row,) = read(out)
    assert (row["instance"], row["m"], row["status"], row["value"]) == (
        "eil51",
        "3",
        "proven",
        "443",
    )
    capsys.readouterr()
    assert script.main(["--instances", "eil51", "--robots", "3", "--out", str(out)]) == 0
    assert read(out) == [row]  # the rerun skipped the case it had
    assert "1 cases: 1 proven" in capsys.readouterr().out
