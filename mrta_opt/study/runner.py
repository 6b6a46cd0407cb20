"""Running a sweep: the runs of a grid on local worker processes or a Dask cluster, into one
store.

Only the calling process writes the store: workers solve and hand back rows
(:func:`~mrta_opt.study.store.make_row`), and each row is added in a transaction of its own as it
arrives, so whatever stops a sweep (a signal, a crash, a power cut) leaves every row received
and no half-written one. A run whose key is in the store already is skipped, so running the
same grid again resumes it.

**Workers.** ``jobs`` processes started by a *forkserver*: a fresh interpreter that has
imported this package and nothing heavier, from which each worker is forked. Not ``fork``
from the caller, which may hold threads (OpenMP teams of an earlier K-means, OR-Tools, numba,
a notebook's own) whose locks a forked child inherits held; not ``spawn``, which would import
the package again in every worker and after every crash. Each worker first loads the code of
every solver of the sweep (:meth:`~mrta_opt.solvers.BaseSolver.prepare`: scikit-learn,
compiled kernels), so no run's ``load_s`` pays for it, limits BLAS/OpenMP pools to one thread
(the workers already fill the cores), and keeps the last few instances it read. Every worker
holds one run at a time, so a stop loses at most ``jobs`` runs in progress. As with any
``multiprocessing`` code, a script that sweeps on workers runs under
``if __name__ == "__main__":`` (each worker imports the main script), and a solver must be
known to a worker by its name: built in, an entry point, ``FILE.py:ATTRIBUTE``, or registered
in an importable module (one registered in the ``__main__`` script is refused; ``jobs=0``
runs it).

**Failures.** A run that raises (a solver bug: ``InternalError``, ``ValidationError``, any
exception) or whose worker dies (a segfault, the OOM killer) stores no row, so the next sweep
tries it again; it is counted and reported with a one-line reason, a dead worker is replaced,
and the sweep goes on. Statuses ``infeasible``, ``no_solution`` and ``time_limit`` are results
like any other and are stored.

**Stopping.** SIGINT or SIGTERM (in the main thread) stops the sweep: no new run starts, rows
already returned are stored, workers are terminated and reaped, and :class:`SweepReport` says
which signal (``interrupted``). Workers ignore SIGINT: a Ctrl-C reaches the whole process
group, and the parent decides.

**Dask.** ``scheduler="tcp://HOST:PORT"`` runs the same runs on a Dask distributed cluster,
``scheduler="local"`` on a :class:`distributed.LocalCluster` of ``jobs`` single-threaded worker
processes; rows stream back as runs finish. Instances are built here and sent to the cluster
(``scatter``), so workers need no access to the files; solvers given as ``FILE.py:ATTRIBUTE``
must be readable at the same path on every worker. Dask retries a run whose worker died
(``distributed.scheduler.allowed-failures``) before reporting it failed.
"""

from __future__ import annotations

import collections
import importlib
import logging
import multiprocessing
import os
import select
import signal
import sqlite3
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing.connection import wait
from typing import Any

from .. import solvers
from ..errors import InputError
from ..instance import Instance
from ..solvers import registry
from . import grid
from .grid import Run
from .store import Store, instance_hash, make_row

log = logging.getLogger(__name__)

#: Called with a dict after each finished run (and once before the first): ``done``,
#: ``total``, ``new``, ``skipped``, ``failed``, ``elapsed_s``, ``eta_s`` (``None`` until a run
#: has finished), and for a finished run ``run`` with ``error`` and ``traceback`` (``None``
#: when it succeeded).
SweepProgress = Callable[[dict[str, Any]], None]

#: What the command line prints when ``--scheduler`` is used without Dask installed.
DASK_MISSING = "--scheduler needs the dask extra: pip install 'mrta-opt[dask]'"

#: Workers that may die holding no run before the sweep gives up (they die as they start).
IDLE_DEATHS = 3


@dataclass
class SweepReport:
    """What a sweep did. ``total`` runs in the grid: ``skipped`` were in the store already,
    ``new`` rows were written, ``failed`` runs raised or lost their worker (``failures``:
    each with its one-line reason); ``interrupted`` is the signal that stopped the sweep,
    ``None`` if it ran to the end."""

    total: int = 0
    skipped: int = 0
    new: int = 0
    failed: int = 0
    failures: list[tuple[Run, str]] = field(default_factory=list)
    interrupted: int | None = None
    elapsed_s: float = 0.0

    @property
    def done(self) -> int:
        """Runs accounted for: in the store (before or now) or failed."""
        return self.skipped + self.new + self.failed

    @property
    def ok(self) -> bool:
        return self.failed == 0 and self.interrupted is None and self.done == self.total


def default_jobs() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def sweep(
    runs: Sequence[Run],
    store: Store | str | os.PathLike[str],
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    progress: SweepProgress | None = None,
) -> SweepReport:
    """Run every run of ``runs`` not in ``store`` yet and add its row.

    Parameters
    ----------
    runs
        From :func:`~mrta_opt.study.grid.expand`; runs not yet through
        :func:`~mrta_opt.study.grid.check` are checked first.
    store
        A :class:`~mrta_opt.study.store.Store` or its path (opened and closed here).
    jobs
        Worker processes (default: :func:`default_jobs`); ``0`` solves in this process, one
        run after the other (for debugging; a crash then ends the sweep).
    scheduler
        ``None``: local worker processes; ``"local"``: a Dask ``LocalCluster`` of ``jobs``
        workers; else the address of a Dask scheduler (``tcp://HOST:PORT``).
    progress
        See :data:`SweepProgress`.

    Returns
    -------
    SweepReport
        The counts; ``interrupted`` if SIGINT or SIGTERM stopped it.
    """
    if jobs is None:
        jobs = default_jobs()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 0:
        raise InputError(f"--jobs: must be an integer >= 0, got {jobs!r}")
    if scheduler is not None:
        require_dask()
    if any(r.key is None for r in runs):
        runs = grid.check(runs)
    own = not isinstance(store, Store)
    db = Store(store) if own else store
    try:
        done = db.keys()
        todo = [r for r in runs if r.key not in done]
        tally = _Tally(db, len(runs), len(runs) - len(todo), progress)
        with _Stopper(in_process=jobs == 0 and scheduler is None) as stopper:
            tally.start()
            if todo and scheduler is not None:
                _run_dask(todo, scheduler, jobs or default_jobs(), tally, stopper)
            elif todo and jobs == 0:
                _run_here(todo, tally, stopper)
            elif todo:
                _run_pool(todo, jobs, tally, stopper)
        report = tally.report
        report.interrupted = stopper.signum
        report.elapsed_s = time.perf_counter() - tally.started
        return report
    finally:
        if own:
            db.close()


def execute(run: Run, instance: Instance | None = None) -> dict[str, Any]:
    """Solve one checked run and return its store row (in whichever process runs it).

    ``instance`` defaults to :func:`~mrta_opt.study.grid.load` of the run's source; either way
    its content hash must still be the one :func:`~mrta_opt.study.grid.check` found.
    """
    if run.key is None or run.instance_hash is None:
        raise ValueError(f"{run.label()}: not checked (pass the runs through grid.check)")
    if instance is None:
        instance = grid.load(run)
    digest = instance_hash(instance)
    if digest != run.instance_hash:
        raise InputError(
            f"{run.source}: the instance changed since the sweep was planned (content hash "
            f"{digest}, planned {run.instance_hash})"
        )
    result = solvers.run(
        instance,
        run.solver,
        seed=run.seed,
        time_limit=run.time_limit,
        bound=run.bound_time or None,
        uncross=run.uncross,
        **run.options,
    )
    row = make_row(
        instance,
        result,
        instance_file=run.instance_file,
        options=run.settings if run.settings is not None else run.options,
        time_limit=run.time_limit,
        bound_time=run.bound_time,
        uncross=run.uncross,
        digest=digest,
    )
    if row["key"] != run.key:
        raise RuntimeError(
            f"the result says solver {result.solver!r}, seed {result.seed!r}, not "
            f"{run.solver_name!r}, {run.seed} as planned: its row would never match the run"
        )
    return row


def require_dask():
    """The ``distributed`` module, or the one line saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise InputError(DASK_MISSING) from None
    return distributed


# --- bookkeeping -----------------------------------------------------------------------------


class _Tally:
    """The parent's side of a sweep: stores rows, counts, reports progress."""

    def __init__(self, store: Store, total: int, skipped: int, progress: SweepProgress | None):
        self.store, self.progress = store, progress
        self.report = SweepReport(total=total, skipped=skipped)
        self.started = time.perf_counter()
        self.finished_here = 0
        self.first_finish: float | None = None

    def start(self) -> None:
        self.started = time.perf_counter()
        self._emit()

    def finished(
        self,
        run: Run,
        row: dict[str, Any] | None,
        error: str | None = None,
        trace: str | None = None,
    ) -> None:
        rep = self.report
        if row is not None:
            try:
                added = self.store.add(row)
            except sqlite3.Error as exc:
                raise InputError(f"--store {self.store.path}: cannot write: {exc}") from None
            if added:
                rep.new += 1
            else:  # another writer stored it meanwhile
                rep.skipped += 1
        else:
            error = error or "failed"
            rep.failed += 1
            rep.failures.append((run, error))
        self.finished_here += 1
        if self.first_finish is None:
            self.first_finish = time.perf_counter()
        self._emit(run=run, error=error if row is None else None, traceback=trace)

    def _emit(self, **about: Any) -> None:
        if self.progress is None:
            return
        rep = self.report
        now = time.perf_counter()
        left = rep.total - rep.done
        eta = None  # from the pace after the first run: loading the solvers' code is done
        if self.finished_here >= 2 and self.first_finish is not None:
            eta = (now - self.first_finish) / (self.finished_here - 1) * left
        self.progress(
            {
                "done": rep.done,
                "total": rep.total,
                "new": rep.new,
                "skipped": rep.skipped,
                "failed": rep.failed,
                "elapsed_s": now - self.started,
                "eta_s": eta,
                **about,
            }
        )


class _Stopper:
    """SIGINT and SIGTERM handlers for the sweep (main thread only): they record the signal
    and wake the parent's wait through a pipe; in-process, they also end the solve under way.
    The previous handlers come back at the end."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, in_process: bool = False) -> None:
        self.signum: int | None = None
        self.in_process = in_process
        self.solving = False
        self._old: dict[int, Any] = {}
        self._r, self._w = os.pipe()
        os.set_blocking(self._w, False)

    def fileno(self) -> int:
        return self._r

    def __enter__(self) -> _Stopper:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        os.close(self._r)
        os.close(self._w)

    def _handle(self, signum: int, frame: object) -> None:
        if self.signum is None:
            self.signum = signum
        try:
            os.write(self._w, b"!")
        except OSError:  # the pipe is full: the parent is awake anyway
            pass
        if self.in_process and self.solving:
            raise KeyboardInterrupt

    def nap(self, seconds: float) -> None:
        """Sleep, waking at once on a signal."""
        select.select([self._r], [], [], seconds)


def _reason(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split()) or '(no message)'}"


# --- in this process -------------------------------------------------------------------------


def _run_here(todo: list[Run], tally: _Tally, stopper: _Stopper) -> None:
    for run in todo:
        if stopper.signum is not None:
            return
        row, error, trace = None, None, None
        stopper.solving = True
        try:
            row = execute(run)
        except KeyboardInterrupt:
            if stopper.signum is not None:
                return  # the run under way is dropped: a rerun does it again
            raise
        except Exception as exc:
            error, trace = _reason(exc), traceback.format_exc()
        finally:
            stopper.solving = False
        tally.finished(run, row, error, trace)


# --- local worker processes ------------------------------------------------------------------


def _warm_list(runs: Sequence[Run]) -> list[tuple[str, dict[str, Any], str | None]]:
    """What each worker loads before its first run: each solver of the sweep with its options,
    and the module that registers it where a worker would not know it by name."""
    seen: dict[tuple[str, str], tuple[str, dict[str, Any], str | None]] = {}
    for run in runs:
        spec = (run.solver, repr(sorted(run.options.items())))
        if spec in seen:
            continue
        module = None
        if registry.FILE_MARK not in run.solver:
            factory = registry.get(run.solver)
            module = getattr(factory, "__module__", None)
            if module == "__main__":
                raise InputError(
                    f"solver {run.solver}: registered in the __main__ script, which worker "
                    f"processes do not run: register it in a module, give it as "
                    f"FILE.py:{getattr(factory, '__qualname__', 'ATTRIBUTE')}, or use jobs=0"
                )
            if module is not None and (
                module.startswith("mrta_opt.") or module.startswith("_mrta_opt_file_solver_")
            ):
                module = None
        seen[spec] = (run.solver, dict(run.options), module)
    return list(seen.values())


def _warm(solver_list: Sequence[tuple[str, dict[str, Any], str | None]]) -> None:
    """Load every solver's code in this worker; one thread for BLAS and OpenMP. A solver that
    fails to load fails its runs, with the reason, when they run."""
    for name, options, module in solver_list:
        try:
            if module is not None:
                importlib.import_module(module)
            solver = registry.make(name, **options)
            prepare = getattr(solver, "prepare", None)
            if callable(prepare):
                prepare()
        except Exception:  # noqa: BLE001  (said by the runs themselves)
            pass
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except Exception:  # noqa: BLE001  (a speed matter only)
        pass


def _attempt(run: Run, instance: Instance | None = None) -> tuple:
    """``("ok", row)`` or ``("error", reason, traceback)``: what a worker sends back."""
    try:
        return ("ok", execute(run, instance))
    except Exception as exc:
        return ("error", _reason(exc), traceback.format_exc())


#: Set before the libraries that read them load, in each worker (unless set already).
_ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def _worker_main(conn, solver_list) -> None:
    """A worker process: warm up, then solve the runs sent until told to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the process group
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    for var in _ONE_THREAD:
        os.environ.setdefault(var, "1")
    _warm(solver_list)
    while True:
        try:
            run = conn.recv()
        except (EOFError, OSError):  # the parent has gone
            return
        if run is None:
            return
        conn.send(_attempt(run))


class _Worker:
    def __init__(self, ctx, solver_list) -> None:
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_worker_main,
            args=(child, solver_list),
            name="mrta-opt-bench-worker",
            daemon=True,  # reaped at exit whatever happens to the sweep
        )
        self.process.start()
        child.close()
        self.run: Run | None = None

    def give(self, run: Run) -> None:
        self.run = run
        self.conn.send(run)

    def stop(self, now: bool) -> None:
        """End the worker: ask it (``now`` false and idle) or terminate it; then reap it."""
        proc = self.process
        if not now and self.run is None:
            try:
                self.conn.send(None)
            except OSError:
                pass
            proc.join(timeout=5)
        if proc.is_alive():
            proc.terminate()
            proc.join(timeout=5)
        if proc.is_alive():
            proc.kill()
            proc.join()
        self.conn.close()


def _context():
    """The forkserver context, its server preloaded with this module (and so the package)."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload([__name__])
    return ctx


def _exit_reason(proc) -> str:
    code = proc.exitcode
    if code is not None and code < 0:
        try:
            return f"worker process killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"worker process killed by signal {-code}"
    return f"worker process died (exit code {code})"


def _run_pool(todo: list[Run], jobs: int, tally: _Tally, stopper: _Stopper) -> None:
    solver_list = _warm_list(todo)
    ctx = _context()
    queue = collections.deque(todo)
    workers = [_Worker(ctx, solver_list) for _ in range(min(jobs, len(queue)))]
    idle_deaths = 0

    def receive(w: _Worker) -> bool:
        """Take the worker's answer if one is there; False if it has none or is gone."""
        try:
            if not w.conn.poll():
                return False
            msg = w.conn.recv()
        except (EOFError, OSError):  # it died: its sentinel says so at once
            w.process.join(timeout=5)
            return False
        run, w.run = w.run, None
        if run is None:
            return True
        if msg[0] == "ok":
            tally.finished(run, msg[1])
        else:
            tally.finished(run, None, msg[1], msg[2])
        return True

    stopped_early = True
    try:
        while stopper.signum is None:
            for w in workers:
                if w.run is None and queue:
                    w.give(queue.popleft())
            busy = [w for w in workers if w.run is not None]
            if not busy:
                break
            ready = wait(
                [w.conn for w in busy] + [w.process.sentinel for w in workers] + [stopper],
                timeout=5.0,
            )
            for k, w in enumerate(workers):
                if w.run is not None and w.conn in ready:
                    receive(w)
                if w.process.sentinel in ready or not w.process.is_alive():
                    while w.run is not None and receive(w):  # an answer sent before dying
                        pass
                    if stopper.signum is not None:
                        break
                    w.process.join()
                    reason = _exit_reason(w.process)
                    if w.run is not None:
                        tally.finished(w.run, None, reason)
                        w.run = None
                    else:
                        idle_deaths += 1
                        if idle_deaths > IDLE_DEATHS:
                            raise RuntimeError(
                                f"bench: {idle_deaths} worker processes died before taking a "
                                f"run (last: {reason})"
                            )
                    w.conn.close()
                    workers[k] = _Worker(ctx, solver_list)
        stopped_early = stopper.signum is not None
    finally:
        for w in workers:  # answers already sent are results returned: store them
            if w.run is not None:
                receive(w)
        for w in workers:
            w.stop(now=stopped_early)


# --- Dask ------------------------------------------------------------------------------------

#: Solvers loaded in this Dask worker process (see :func:`_dask_attempt`).
_warmed: set[str] = set()


def _dask_attempt(run: Run, instance: Instance, solver_list) -> tuple:
    """A Dask task: warm this worker on its first run of a sweep, then solve."""
    token = repr(solver_list)
    if token not in _warmed:
        _warm(solver_list)
        _warmed.add(token)
    return _attempt(run, instance)


@contextmanager
def _client(address: str, jobs: int) -> Iterator[Any]:
    distributed = require_dask()
    if address == "local":
        cluster = distributed.LocalCluster(
            n_workers=jobs,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
            preload=[__name__],  # dask_setup: the workers leave Ctrl-C to this process
        )
        client = distributed.Client(cluster)
    else:
        cluster = None
        try:
            client = distributed.Client(address, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"--scheduler {address}: cannot connect: {_reason(exc)}") from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def dask_setup(worker: Any) -> None:
    """Dask's preload hook, run as each worker of a ``LocalCluster`` of :func:`sweep` starts:
    it ignores SIGINT. A Ctrl-C reaches the whole process group; the sweep stops on it and
    closes the cluster itself."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _outcome(fut) -> tuple:
    """What a finished Dask future says, as a worker's answer."""
    try:
        if fut.status == "finished":
            return fut.result()
        exc = fut.exception()
        return ("error", _reason(exc) if exc is not None else f"Dask: {fut.status}", None)
    except Exception as exc:  # cancelled, lost with its worker
        return ("error", f"Dask: {_reason(exc)}", None)


def _run_dask(todo: list[Run], address: str, jobs: int, tally: _Tally, stopper: _Stopper) -> None:
    distributed = require_dask()
    solver_list = _warm_list(todo)
    with _client(address, jobs) as client:
        threads = sum(client.nthreads().values()) or jobs
        window = max(2 * threads, 4)
        queue = collections.deque(todo)
        pending = collections.Counter(_fleet(r) for r in todo)
        scattered: dict[tuple, Any] = {}
        flying: dict[str, tuple[Run, Any]] = {}
        completed = distributed.as_completed()
        tag = uuid.uuid4().hex[:8]

        def submit(run: Run) -> None:
            fleet = _fleet(run)
            if fleet not in scattered:
                scattered[fleet] = client.scatter(grid.load(run), hash=False)
            fut = client.submit(
                _dask_attempt,
                run,
                scattered[fleet],
                solver_list,
                key=f"mrta-opt-run-{run.key}-{tag}",
                pure=False,
            )
            flying[fut.key] = (run, fut)
            completed.add(fut)

        try:
            while stopper.signum is None and (queue or flying):
                while queue and len(flying) < window:
                    submit(queue.popleft())
                batch = completed.next_batch(block=False)
                if not batch:
                    stopper.nap(0.05)
                    continue
                for fut in batch:
                    run, _ = flying.pop(fut.key)
                    fleet = _fleet(run)
                    pending[fleet] -= 1
                    if not pending[fleet]:
                        scattered.pop(fleet, None)  # released on the cluster
                    if stopper.signum is not None and fut.status != "finished":
                        continue  # cancelled by the stop, not failed
                    msg = _outcome(fut)
                    if msg[0] == "ok":
                        tally.finished(run, msg[1])
                    else:
                        tally.finished(run, None, msg[1], msg[2])
        finally:
            for fut in completed.next_batch(block=False) if flying else []:
                run, _ = flying.pop(fut.key, (None, None))
                msg = _outcome(fut) if run is not None else ("error",)
                if msg[0] == "ok":  # returned before the stop: kept
                    tally.finished(run, msg[1])
            if flying:
                client.cancel([f for _, f in flying.values()], force=True)


def _fleet(run: Run) -> tuple:
    """What makes a run's instance: its source and fleet."""
    return (run.source, run.robots, run.budget, run.allow_idle)
