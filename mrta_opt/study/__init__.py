"""Studies: sweeps of instances x solvers x seeds into a results store, and what is read from it.

:mod:`.store` keeps the rows (SQLite), :mod:`.grid` expands a sweep's grid, :mod:`.runner` runs it
on local processes or a Dask cluster, :mod:`.results` summarises and exports the store and scores
solutions from elsewhere. Nothing here is imported by ``import mrta_opt``.
"""
