"""The notebooks: each .ipynb is paired with a jupytext .py script holding the same cells, and
both are committed (CI executes the .ipynb; diffs are read in the .py)."""

from __future__ import annotations

from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def _cells(path: Path) -> list[tuple[str, str]]:
    return [(c.cell_type, c.source.strip()) for c in jupytext.read(path).cells]


def test_notebooks_exist() -> None:
    names = {p.stem for p in NOTEBOOKS}
    assert {"paper_reproduction", "gap_analysis"} <= names


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_matches_its_script(notebook: Path) -> None:
    script = notebook.with_suffix(".py")
    assert script.exists(), f"{script.name}: the paired script is missing"
    assert _cells(notebook) == _cells(script), (
        f"{notebook.name} and {script.name} differ: run `jupytext --sync {script}`"
    )


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_has_no_outputs(notebook: Path) -> None:
    nb = jupytext.read(notebook)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        f"{notebook.name}: commit it without outputs (CI executes it)"
    )
