"""Compile the numba kernels into their disk cache (``cache=True``) before the test suite, in
two processes at once (``PYTHONPATH=. python .ci/warm_kernels.py 0`` and ``... 1``, one per
core, while the package installs: the cache sits next to the source files, which the editable
install then imports as they are): a fresh
clone compiles every kernel variant once (about a minute each for the local search's four:
min-sum, task types, makespan, both), and the test workers then load them from the cache
instead of compiling the same variant side by side. Nothing here is a test; a kernel this
misses is compiled where it is first used."""

import sys

from mrta_opt.search.local_search import load_kernels, tiny_instance
from mrta_opt.search.split import load_kernel as load_split
from mrta_opt.search.subsets import load_kernels as load_subsets
from mrta_opt.search.tsp import load_kernel as load_lk
from mrta_opt.search.two_opt import load_kernel as load_two_opt
from mrta_opt.solvers.ga import GeneticAlgorithm  # the module itself: mrta-opt may be installing

lane = int(sys.argv[1]) if len(sys.argv) > 1 else None
variants = ((False, False), (True, True), (False, True), (True, False))  # (types, makespan)
for i, (types, makespan) in enumerate(variants):
    if lane is None or i % 2 == lane:
        load_kernels(tiny_instance(types=types, makespan=makespan))
if lane in (None, 1):
    GeneticAlgorithm().prepare()  # the split and the insertion kernels (after the min-sum ones)
    load_split()
if lane in (None, 0):
    load_subsets()
    load_two_opt()
    load_lk()
print(f"kernels compiled (lane {'all' if lane is None else lane})")
