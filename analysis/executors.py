"""Running a campaign's cases: serially, on local processes, or on Dask.

Results stream to a JSON Lines journal (``<out>/<name>.jsonl``, one case per
line, flushed and fsynced as each task finishes), so an interrupted campaign
loses nothing already done and ``resume=True`` runs only the missing cases;
at the end the journal is also written as a CSV table (``<out>/<name>.csv``).
JSON Lines is the journal because a case that failed has fewer columns than
one that ran: each line carries its own keys.  The journal's rules (definition
fingerprint, folder lock, torn lines) live in :mod:`nsvctl.analysis.journal`.

Cases are grouped into tasks of ``campaign.batch_size`` so scheduling overhead
stays small.  The process executor survives the loss of a worker: when one
dies (``BrokenProcessPool``), the tasks it took down run again on a fresh pool,
so every case ends in the journal exactly once; its workers die with the main
process (``PR_SET_PDEATHSIG`` on Linux) and leave Ctrl-C to it.  The Dask
executor uses ``dask.distributed``: a ``LocalCluster`` when no scheduler
address is given, else the existing cluster at that address (refused after
:data:`CONNECT_TIMEOUT_S` when unreachable, before any file is written); a
task lost with a dead worker is recomputed by the scheduler and its rows are
written once, when its result arrives.
"""

from contextlib import closing, contextmanager
import csv
import math
import os
import signal
import sys
import time

from nsvctl.extras import require
from nsvctl.engine.progress import progress_bar
from nsvctl.validate import check_choice, check_integer

from .campaign import evaluate_batch
from .choices import EXECUTORS  # re-exported: the CLI reads it there
from .journal import folder_lock, journal_line, open_journal, output_path

__all__ = [
    "EXECUTORS",
    "CONNECT_TIMEOUT_S",
    "MAX_POOL_LOSSES",
    "run_campaign",
    "pending_batches",
    "task_executor",
    "write_csv",
]

CONNECT_TIMEOUT_S = 5
"""Seconds to reach an existing Dask scheduler before the run is refused."""
MAX_POOL_LOSSES = 5
"""Worker losses after which the process executor gives up (the journal keeps every finished
case; ``--resume`` continues once the cause is fixed)."""


def pending_batches(campaign, done):
    """Index batches of the cases not in ``done``, ``campaign.batch_size`` each.

    Parameters
    ----------
    campaign : Campaign
    done : set of int
        Indices of the cases already recorded.

    Returns
    -------
    list of list of int
    """
    todo = [i for i in range(campaign.cases) if i not in done]
    size = campaign.batch_size
    return [todo[k : k + size] for k in range(0, len(todo), size)]


def _worker_start(main_pid):
    """Process-pool initializer: die with the process that started the worker, leave Ctrl-C
    to the main process (pid ``main_pid``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    try:
        os.kill(main_pid, 0)
    except ProcessLookupError:  # the main process died before the prctl
        os._exit(1)


class _Pool:
    """A process pool kept for several calls, replaced by a fresh one when a worker dies."""

    def __init__(self, workers):
        self.workers, self.pool, self.losses = workers, None, 0

    def _fresh(self):
        from concurrent.futures import ProcessPoolExecutor

        if self.pool is None:
            self.pool = ProcessPoolExecutor(
                max_workers=self.workers, initializer=_worker_start, initargs=(os.getpid(),)
            )
        return self.pool

    def run(self, function, tasks):
        """``(position, result)`` of every task, resubmitting what a dead worker took down."""
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        pending = list(range(len(tasks)))
        while pending:
            pool, futures, broken = self._fresh(), {}, False
            try:
                for k in pending:
                    futures[pool.submit(function, *tasks[k])] = k
                for fut in as_completed(futures):
                    if isinstance(fut.exception(), BrokenProcessPool):
                        broken = True
                        break
                    pending.remove(futures[fut])
                    yield futures[fut], fut.result()
            except BrokenProcessPool:  # it broke while the tasks were being submitted
                broken = True
            finally:
                if broken or pending:  # broken, or the caller stopped early: drop this pool
                    pool.shutdown(wait=False, cancel_futures=True)
                    self.pool = None
            for fut, k in futures.items():  # finished before the pool broke
                if k in pending and fut.done() and not fut.cancelled() and not fut.exception():
                    pending.remove(k)
                    yield k, fut.result()
            if pending:
                self.losses += 1
                if self.losses >= MAX_POOL_LOSSES:
                    raise ChildProcessError(
                        f"process executor: workers died {self.losses} times; the journal "
                        "keeps every finished case, --resume continues"
                    )

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=True)
            self.pool = None


@contextmanager
def _serial(workers, scheduler):
    yield lambda function, tasks: ((k, function(*task)) for k, task in enumerate(tasks))


@contextmanager
def _processes(workers, scheduler):
    pool = _Pool(workers)
    try:
        yield pool.run
    finally:
        pool.close()


@contextmanager
def _dask(workers, scheduler):
    distributed = require("distributed", "the Dask executor (--executor dask, --scheduler)")
    Client, LocalCluster = distributed.Client, distributed.LocalCluster
    as_completed = distributed.as_completed
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, ValueError, TypeError) as exc:
            raise ValueError(
                f"--scheduler={scheduler!r}: cannot reach a Dask scheduler within "
                f"{CONNECT_TIMEOUT_S} s ({' '.join(str(exc).split())})"
            ) from None

    def run(function, tasks):
        futures = client.map(function, *zip(*tasks), pure=False) if tasks else []
        position = {fut.key: k for k, fut in enumerate(futures)}
        for fut, result in as_completed(futures, with_results=True):
            yield position[fut.key], result

    try:
        yield run
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


_RUNNERS = {"serial": _serial, "processes": _processes, "dask": _dask}


def task_executor(executor="processes", workers=None, scheduler=None):
    """A context manager that yields ``run(function, tasks)``: tasks on an executor.

    ``run`` calls ``function(*task)`` for every argument tuple of ``tasks``
    and yields ``(position, result)`` pairs as the tasks finish (in any order
    but the serial one's); it can be called many times while the executor is
    open (the process pool and the Dask cluster are started once).  Campaigns
    (:func:`run_campaign`) and tunings (:mod:`nsvctl.analysis.tune`) run on it.

    Parameters
    ----------
    executor : {"processes", "serial", "dask"}
        ``scheduler`` implies ``"dask"``.
    workers : int, optional
        Processes / local Dask workers (default: all cores).
    scheduler : str, optional
        Address of an existing Dask scheduler (refused after
        :data:`CONNECT_TIMEOUT_S` when unreachable).

    Returns
    -------
    contextlib.AbstractContextManager
        Its ``with`` value is ``run(function, tasks)``, a generator of
        ``(position, result)``.
    """
    if scheduler is not None:
        executor = "dask"
    check_choice("executor", executor, EXECUTORS)
    workers = os.cpu_count() if workers is None else check_integer("workers", workers, 1)
    return _RUNNERS[executor](workers, scheduler)


def run_campaign(
    campaign,
    out,
    *,
    executor="processes",
    workers=None,
    scheduler=None,
    resume=False,
    progress=True,
):
    """Run every case of a campaign (or, with ``resume``, every missing one).

    The executor is made ready first (so an unreachable scheduler leaves no
    file behind), then the output folder is locked for the run and its files
    are checked against the campaign (:func:`nsvctl.analysis.journal.open_journal`).

    Parameters
    ----------
    campaign : Campaign
    out : str
        Output folder (definition, journal, CSV).
    executor : {"processes", "serial", "dask"}
        Where the tasks run; ``scheduler`` implies ``"dask"``.
    workers : int, optional
        Processes / local Dask workers (default: all cores).
    scheduler : str, optional
        Address of an existing Dask scheduler, e.g. ``"tcp://host:8786"``.
    resume : bool
        Keep the journal's rows and run only the missing cases; refused if the
        journal was written for another definition.  Without it an existing
        journal is an error (nothing is overwritten or appended by accident).
    progress : bool
        Progress bar with rate and ETA.

    Returns
    -------
    list of dict
        All rows, sorted by case index, as they are in the journal (a
        non-finite number is ``None``, written ``null``).
    """
    if scheduler is not None:
        executor = "dask"
    with task_executor(executor, workers, scheduler) as run, folder_lock(out):
        done, journal = open_journal(campaign, out, resume)
        batches = pending_batches(campaign, done)
        bar = progress_bar(sum(map(len, batches)), progress, f"campaign {campaign.name}", "case")
        start = time.perf_counter()
        tasks = [(campaign, batch) for batch in batches]
        with journal, closing(run(evaluate_batch, tasks)) as results:
            for _, rows in results:
                for row in rows:
                    done[row["index"]] = row
                    journal.write(journal_line(row))
                journal.flush()
                os.fsync(journal.fileno())
                bar.update(len(rows))
        bar.close()
        rows = [done[i] for i in sorted(done)]
        write_csv(rows, output_path(campaign, out, ".csv"))
    if progress:
        elapsed = time.perf_counter() - start
        print(f"{len(batches)} tasks on {executor} in {elapsed:.1f} s")
    return rows


def write_csv(rows, path):
    """All rows as one CSV table (columns: the union of the rows' keys, index first).

    Parameters
    ----------
    rows : list of dict
        The result rows (NaN written as an empty cell).
    path : str
        The file written.

    Returns
    -------
    str
        ``path``.
    """
    columns = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
            )
    return path
