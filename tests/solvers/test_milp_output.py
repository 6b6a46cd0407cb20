"""What the exact solver prints: nothing of OR-Tools' SCIP event-handler noise, and its log
(``verbose``) on stderr, never mixed into the summary on stdout (issue 8)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from helpers import INSTANCES


def _solve(*options):
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "mrta_opt.cli",
            "solve",
            str(INSTANCES / "paper-s0.vrp"),
            "--solver",
            "milp",
            "--bound-time",
            "0",
            *options,
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_scip_solve_prints_no_event_handler_errors():
    proc = _solve()
    assert proc.returncode == 0, proc.stderr
    assert "SCIPcatchEvent" not in proc.stderr and "gscip_event_handler" not in proc.stderr
    assert "optimal" in proc.stdout


@pytest.mark.parametrize("backend", ["scip", "cbc"])
def test_verbose_log_goes_to_stderr_not_into_the_summary(backend):
    proc = _solve("--backend", backend, "-O", "verbose=True")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("instance paper-s0") and lines[1].startswith("solver milp")
    assert "presolv" not in proc.stdout.lower()  # SCIP and CBC both log their presolve
    assert "presolv" in proc.stderr.lower()
