"""Test helpers: small instances built in memory, and where the instance files live."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mrta_opt.instance import Instance

ROOT = Path(__file__).resolve().parents[1]
INSTANCES = ROOT / "instances"
REFERENCE = ROOT.parent / "shared" / "reference"


def euclidean(coords, **kw) -> Instance:
    """An unrounded Euclidean instance on ``coords`` (the first point is the depot)."""
    c = np.asarray(coords, dtype=float)
    cost = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1))
    return Instance(cost=cost, coords=c, **kw)


def uniform(n_sites: int, seed: int = 0, **kw) -> Instance:
    """Depot at the origin, ``n_sites`` sites uniform in [0, 100]^2."""
    rng = np.random.default_rng(seed)
    return euclidean(np.vstack([[0.0, 0.0], rng.uniform(0, 100, (n_sites, 2))]), **kw)


def paper_files() -> list[Path]:
    """The bundled paper-scenario instances, seed order."""
    return sorted(INSTANCES.glob("paper-s*.vrp"), key=lambda p: int(p.stem.split("-s")[1]))
