"""The command line as users of serious solvers expect it (issue 8): progress on stderr, -q/-v,
--version and help, solver options listed, errors before work, distinct exit codes, honest
limits, the default solver, and JSON records a run can be repeated from."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time

import pytest
from helpers import INSTANCES, ROOT, run_cli, uniform

import mrta_opt
from mrta_opt import cli, solvers
from mrta_opt.io.results import JSON_KEYS

PAPER = str(INSTANCES / "paper-s0.vrp")
OPTIMUM = 721.754397  # paper-s0's proven optimum (instances/optima.csv)
LINE = re.compile(r"^\s*(\d+\.\d)s\s")  # a progress line: wall time first


def cli_process(*args: str, patch: str = "", timeout: float = 300) -> subprocess.CompletedProcess:
    """``mrta-opt ARGS`` in a fresh process, after ``patch`` (code run on ``mrta_opt.cli``
    imported as ``cli``, e.g. a shorter heartbeat)."""
    code = f"import sys\nimport mrta_opt.cli as cli\n{patch}\nsys.exit(cli.main(sys.argv[1:]))"
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=timeout
    )


def progress_times(err: str) -> list[float]:
    return [float(m.group(1)) for line in err.splitlines() if (m := LINE.match(line))]


# --- 1. progress, -q, -v, a quiet library ---------------------------------------------------


def test_progress_lines_heartbeat_and_rate():
    # paper-s0 reaches its optimum in a few ms, then reports nothing: the heartbeat shows
    heartbeat, limit = 0.8, 3.0
    proc = cli_process(
        "solve", PAPER, "--time-limit", str(limit), "--bound-time", "0",
        patch=f"cli.HEARTBEAT_S = {heartbeat}",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert lines[0].startswith("mrta-opt ") and "cluster-ls on paper-s0" in lines[0]
    assert lines[1].split() == ["time", "best", "bound", "gap", "event"]
    assert len(progress_times(proc.stderr)) == len(lines) - 2  # nothing else on stderr
    # from the first solution on: alive to the end, and at most a few lines a second
    first = next(k for k, line in enumerate(lines) if "new best" in line)
    times = progress_times("\n".join(lines[first:]))
    gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
    assert gaps and max(gaps) <= heartbeat + cli.PROGRESS_INTERVAL_S + 1.0, times  # busy CI
    assert min(gaps) >= cli.PROGRESS_INTERVAL_S - 0.1
    # the first line after PROGRESS_DELAY_S of search, the last within a heartbeat of its end
    assert times[-1] - times[0] >= limit - cli.PROGRESS_DELAY_S - heartbeat - 0.5
    assert any("searching" in line for line in lines)  # the heartbeat
    assert not progress_times(proc.stdout) and "new best" not in proc.stdout  # the summary
    assert "status time_limit" in proc.stdout


def test_a_quick_solve_shows_no_progress():
    proc = cli_process("solve", PAPER, "--bound-time", "0")  # 0.05 s of search, 1-2 s loading
    assert proc.returncode == 0 and proc.stderr == ""


def test_quiet_prints_only_the_summary():
    proc = cli_process(
        "solve", PAPER, "-q", "--time-limit", "1.5", "--allow-idle", "--solver", "cluster-2opt",
        patch="cli.PROGRESS_DELAY_S = 0.0; cli.HEARTBEAT_S = 0.3",
    )  # fmt: skip
    assert proc.returncode == 0
    assert proc.stderr == ""  # no progress, and not the --allow-idle warning either
    assert proc.stdout.startswith("instance paper-s0:") and "total cost" in proc.stdout


def test_verbose_shows_every_events_fields(capsys):
    # the code loaded first (a line's time counts loading, over 1 s in a fresh process), so that
    # the first line's time is the search's: under -v lines come from its start
    run_cli(capsys, "solve", PAPER, "-q", "--solver", "ga", "--time-limit", "0.1")
    code, out, err = run_cli(capsys, "solve", PAPER, "-v", "--solver", "ga", "--time-limit", "1")
    assert code == 0, err
    times = progress_times(err)
    assert times and times[0] < cli.PROGRESS_DELAY_S  # from the start under -v
    assert "generation=" in err  # the event's own fields
    assert "generation=" not in out


def test_progress_log_throttles_and_flushes(caplog, monkeypatch):
    monkeypatch.setattr(cli, "PROGRESS_DELAY_S", 0.0)
    caplog.set_level("INFO", logger="mrta_opt.cli")
    with cli.ProgressLog("intro") as progress:
        for k in range(2000):
            progress({"time": 0.0, "best_cost": 1000.0 - k * 0.1, "bound": 500.0})
    assert not any(t.name == "mrta-opt-progress" for t in threading.enumerate())
    lines = [r.getMessage() for r in caplog.records]
    assert lines[0] == "intro" and "gap" in lines[1]
    assert 3 <= len(lines) <= 5  # a line, then later ones replaced by the last: 2000 events
    assert "800.1" in lines[-1] and "500" in lines[-1] and "%" in lines[-1]


def test_the_library_prints_nothing(capfd):
    res = mrta_opt.solve(mrta_opt.load_instance(PAPER), solver="cluster-ls", seed=0)
    assert res.solution is not None
    out, err = capfd.readouterr()
    assert out == "" and err == ""


@pytest.mark.slow
def test_a_long_large_solve_shows_progress_every_five_seconds(tmp_path):
    from mrta_opt.generate import paper_instance
    from mrta_opt.io import tsplib

    # 10,000 sites for 60 s; CI's small size (MRTA_SMALL=1): 2,000 sites for 20 s
    small = os.environ.get("MRTA_SMALL") == "1"
    sites, limit = (2000, 20) if small else (10000, 60)
    path = tmp_path / f"u{sites}.vrp"
    tsplib.write(paper_instance(sites=sites, robots=20, budget=None), path)
    t0 = time.perf_counter()
    proc = cli_process("solve", str(path), "--time-limit", str(limit), timeout=400)
    wall = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr
    times = progress_times(proc.stderr)
    gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
    assert times[0] <= 5 and times[-1] >= limit - 2 and max(gaps) <= 5.0, times
    assert len(times) <= 4 * times[-1] + 5 and wall < 2 * limit
    quiet = cli_process("solve", str(path), "-q", "--time-limit", "5", timeout=400)
    assert quiet.returncode == 0 and quiet.stderr == ""


# --- 2. version, help, solver options -------------------------------------------------------


def test_version_and_help():
    proc = cli_process("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"mrta-opt {mrta_opt.__version__}"
    proc = cli_process("solve", "--help")
    assert proc.returncode == 0
    assert "``" not in proc.stdout and ":func:" not in proc.stdout
    flat = " ".join(proc.stdout.split())
    assert "(default: cluster-ls)" in flat and "(default: 5," in flat
    assert "(default: None)" not in flat and "(default: False)" not in flat
    assert "exit codes:" in proc.stdout
    for code in cli.EXIT_CODES:
        assert re.search(rf"^\s+{code}\s", proc.stdout, re.MULTILINE)


def test_solvers_verbose_and_by_name_list_options(capsys):
    code, out, _ = run_cli(capsys, "solvers", "cluster-ls")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("cluster-ls ")
    assert lines[1].startswith("    supports: sum")  # what it declares, objectives first
    options = {line.split()[0]: line for line in lines[2:]}
    assert set(options) == set(solvers.option_names("cluster-ls"))
    assert "stall = 200" in options["stall"] and "rounds without a new best" in options["stall"]
    assert all("``" not in line and ":func:" not in line for line in lines)
    code, out, _ = run_cli(capsys, "solvers", "-v")
    assert code == 0
    for name in solvers.available():
        for option in solvers.option_names(name):
            assert re.search(rf"^    {option} = \S.*  \S", out, re.MULTILINE), (name, option)
    code, _, err = run_cli(capsys, "solvers", "nope")
    assert code == 2 and "unknown solver 'nope'" in err


def test_parameter_docs_take_the_first_sentence():
    doc = """Title.

    Parameters
    ----------
    a, b : int
        First ``a`` and :func:`~mrta_opt.search.uncross` (e.g. 5). Second sentence.
    c
        Only one.

    Returns
    -------
    x
        Not a parameter.
    """
    import inspect

    docs = cli.parameter_docs(inspect.cleandoc(doc))
    assert docs == {"a": "First a and uncross (e.g. 5).", "b": docs["a"], "c": "Only one."}


# --- 3. errors before work, exit codes ------------------------------------------------------


@pytest.mark.parametrize(
    "flag, name, words",
    [
        ("--output", "no/such/dir/o.json", "no directory"),
        ("--sol", ".", "is a directory"),
        ("--plot", "routes.bmpx", "unknown image extension .bmpx"),
        ("--plot-trace", "trace", "unknown image extension (none)"),
        ("--output", "file.txt/o.json", "cannot write"),
    ],
)
def test_output_paths_are_checked_before_the_solve(
    tmp_path, monkeypatch, capsys, flag, name, words
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file.txt").write_text("")
    monkeypatch.setattr(solvers, "run", lambda *a, **k: pytest.fail("solved before the check"))
    code, out, err = run_cli(capsys, "solve", PAPER, flag, name)
    assert code == cli.EXIT_BAD_INPUT and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and flag in lines[0] and words in lines[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]  # nothing left behind


@pytest.mark.skipif(not hasattr(sys, "getuid") or sys.getuid() == 0, reason="root writes anyway")
def test_an_unwritable_directory_is_refused(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    code, _, err = run_cli(capsys, "solve", PAPER, "--output", str(locked / "o.json"))
    assert code == 2 and "Permission denied" in err


def test_an_existing_output_file_is_not_touched_by_the_check(tmp_path, capsys):
    out_json = tmp_path / "o.json"
    out_json.write_text("old")
    code, _, _ = run_cli(capsys, "solve", PAPER, "--output", str(out_json), "--budget", "50")
    assert code == cli.EXIT_BAD_INPUT  # infeasible: exits after the record is written
    assert json.loads(out_json.read_text())["status"] == "infeasible"


def test_no_solution_and_bad_input_have_their_own_codes(capsys):
    code, _, err = run_cli(capsys, "solve", PAPER, "--solver", "greedy", "--budget", "300")
    assert code == cli.EXIT_NO_SOLUTION == 1 and "found no solution" in err
    code, _, err = run_cli(capsys, "solve", PAPER, "--budget", "50")
    assert code == cli.EXIT_BAD_INPUT == 2 and "infeasible" in err
    assert len({*cli.EXIT_CODES}) == len(cli.EXIT_CODES) == 7


BOOM = """
import mrta_opt.solvers as s
def boom(*args, **kwargs):
    {raise_it}
s.run = boom
"""


def test_an_internal_error_is_one_line_that_says_bug():
    patch = BOOM.format(
        raise_it="from mrta_opt.errors import InternalError; "
        "raise InternalError('bound 5 above\\nthe cost 4')"
    )
    proc = cli_process("solve", PAPER, patch=patch)
    assert proc.returncode == cli.EXIT_INTERNAL_ERROR == 4
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "internal error" in lines[0] and "bug" in lines[0], proc.stderr
    assert "InternalError: bound 5 above the cost 4" in lines[0] and "-v" in lines[0]
    proc = cli_process("solve", PAPER, "-v", patch=patch)
    assert proc.returncode == 4 and "Traceback" in proc.stderr and "boom" in proc.stderr


def test_out_of_memory_is_one_line_with_sizes():
    patch = BOOM.format(raise_it="import numpy as np; np.ones((2 * 10**7, 2 * 10**7))")
    proc = cli_process("solve", PAPER, patch=patch)
    assert proc.returncode == cli.EXIT_OUT_OF_MEMORY == 3
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    line = lines[0]
    assert line.startswith("mrta-opt: error: out of memory: asked for ")
    assert "(a 20000000 x 20000000 float64 array)" in line and "TiB" in line
    assert re.search(r"only [\d.]+ [KMGT]iB is available", line) and "fits up to about n = " in line


def test_memory_message_without_a_shape():
    text = cli.memory_message(MemoryError())
    assert text.startswith("out of memory: an allocation failed") and "\n" not in text


# --- 4. honest limits -----------------------------------------------------------------------


BUILT_IN = ["cluster-2opt", "cluster-ls", "ga", "greedy", "milp", "ortools-routing", "pyvrp",
            "subset-dp"]  # fmt: skip


def test_every_built_in_solver_honours_time_limits_and_says_whom_it_uses():
    assert all(solvers.get(n).honours_time_limit for n in BUILT_IN)  # bench_time_limits.py
    assert {n for n in BUILT_IN if solvers.get(n).uses_every_robot} == {"cluster-2opt", "greedy"}


def test_uses_every_robot_is_true_of_the_solvers():
    # no budget, idle robots allowed: joining two routes never costs more (triangle
    # inequality), so a min-sum search leaves robots idle; one cluster per robot does not
    inst = uniform(12, seed=4, n_robots=3, allow_idle=True)
    used = {
        n: sum(1 for r in mrta_opt.solve(inst, solver=n, bound=None).solution.routes if r)
        for n in ["cluster-2opt", "greedy", "cluster-ls", "ga"]
    }
    assert used["cluster-2opt"] == used["greedy"] == 3
    assert used["cluster-ls"] < 3 and used["ga"] < 3


class _Stubborn(solvers.get("greedy")):
    honours_time_limit = False


def test_a_solver_that_overruns_time_limits_says_so_once(capsys):
    solvers.register("stubborn-test", _Stubborn)
    try:
        code, _, err = run_cli(
            capsys, "solve", PAPER, "--solver", "stubborn-test", "--time-limit", "1"
        )
        assert code == 0
        assert err.count("does not honour a time limit") == 1
        assert err.startswith("mrta-opt: warning: --time-limit: stubborn-test")  # named by register
        code, _, err = run_cli(capsys, "solve", PAPER, "--solver", "stubborn-test")
        assert "honour" not in err
    finally:
        solvers.unregister("stubborn-test")
    code, _, err = run_cli(capsys, "solve", PAPER, "--time-limit", "0.2")
    assert code == 0 and "warning" not in err


def test_allow_idle_with_a_solver_that_uses_every_robot_says_so(capsys):
    code, _, err = run_cli(capsys, "solve", PAPER, "--allow-idle", "--solver", "cluster-2opt")
    assert code == 0
    lines = [line for line in err.splitlines() if "--allow-idle" in line]
    assert len(lines) == 1 and "cluster-2opt" in lines[0] and "cluster-ls" in lines[0]
    code, _, err = run_cli(capsys, "solve", PAPER, "--allow-idle", "--solver", "cluster-ls")
    assert code == 0 and "--allow-idle" not in err


# --- 5. the default solver ------------------------------------------------------------------


def test_the_default_is_a_near_optimal_crossing_free_plan(capsys):
    code, out, _ = run_cli(capsys, "solve", PAPER)
    assert code == 0 and "solver cluster-ls" in out
    cost = float(re.search(r"total cost ([\d.]+)", out).group(1))
    assert cost <= OPTIMUM * 1.01 and "crossings 0" in out


def test_readme_starts_with_the_default_and_the_papers_method():
    block = (ROOT / "README.md").read_text().split("```")[1]
    commands = [line for line in block.splitlines()[1:] if line.strip()]
    assert len(commands) == 2
    assert "mrta-opt solve instances/paper-s0.vrp" in commands[0]
    assert "--solver cluster-2opt" in commands[0]


# --- 6. JSON records ------------------------------------------------------------------------


def test_the_json_record_repeats_the_run(tmp_path, capsys):
    first = tmp_path / "a.json"
    code, _, err = run_cli(
        capsys, "solve", PAPER, "--robots", "3", "--budget", "600", "-O", "stall=50",
        "--seed", "3", "--bound-time", "1", "--output", str(first),
    )  # fmt: skip
    assert code == 0, err
    record = json.loads(first.read_text())
    assert tuple(record) == JSON_KEYS and JSON_KEYS[:16] == (
        "instance", "solver", "seed", "n_robots", "budgets", "status", "routes", "route_costs",
        "total_cost", "makespan", "load_balance", "crossings", "runtime_s", "load_s",
        "lower_bound", "gap",
    )  # fmt: skip
    assert record["objective"] == "sum" and record["version"] == mrta_opt.__version__
    assert record["instance_file"] == str((INSTANCES / "paper-s0.vrp").resolve())
    assert record["time_limit"] is None and record["allow_idle"] is False
    assert record["uncross"] is False and record["bound_time"] == 1
    assert record["options"]["stall"] == 50 and record["options"]["neighbours"] == 16
    assert set(record["options"]) == set(solvers.option_names("cluster-ls"))
    assert "ruin-and-recreate rounds" in record["message"]
    # the run again, from the record alone
    again = tmp_path / "b.json"
    args = ["solve", record["instance_file"], "--solver", record["solver"]]
    args += ["--seed", str(record["seed"]), "--robots", str(record["n_robots"])]
    args += ["--budget", ",".join(str(b) for b in record["budgets"])]
    args += ["--bound-time", str(record["bound_time"])]
    for key, value in record["options"].items():
        args += ["-O", f"{key}={value!r}"]
    assert run_cli(capsys, *args, "--output", str(again))[0] == 0
    repeat = json.loads(again.read_text())
    assert repeat["routes"] == record["routes"] and repeat["total_cost"] == record["total_cost"]


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("warm_start=none", None),
        ("warm_start=NONE", None),
        ("warm_start=None", None),
        ("uncross=false", False),
        ("uncross=True", True),
        ("uncross=TRUE", True),
        ("backend=cbc", "cbc"),
        ("warm_start=nonesuch", "nonesuch"),
        ("stall=50", 50),
    ],
)
def test_an_option_reads_none_true_and_false_in_any_case(text, value):
    from mrta_opt.cli import _option

    key, got = _option(text)
    assert key == text.partition("=")[0] and got == value and type(got) is type(value)


def test_a_lowercase_none_turns_the_warm_start_off(capsys, tmp_path):
    out = tmp_path / "a.json"
    args = ["solve", PAPER, "--solver", "milp", "-O", "warm_start=none", "--time-limit", "20"]
    assert run_cli(capsys, *args, "--output", str(out))[0] == 0
    record = json.loads(out.read_text())
    assert record["options"]["warm_start"] is None and record["status"] == "optimal"
