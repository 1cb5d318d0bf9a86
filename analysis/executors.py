"""Running a campaign's cases: serially, on local processes, or on Dask.

Results stream to a JSON Lines journal (``<out>/<name>.jsonl``, one case per
line, flushed as each task finishes), so an interrupted campaign loses nothing
already done and ``resume=True`` runs only the missing cases; at the end the
journal is also written as a CSV table (``<out>/<name>.csv``).  JSON Lines is
the journal because a case that failed has fewer columns than one that ran:
each line carries its own keys, and a line cut by a crash is simply dropped.

Cases are grouped into tasks of ``campaign.batch_size`` so scheduling overhead
stays small.  The Dask executor uses ``dask.distributed``: a ``LocalCluster``
when no scheduler address is given, else the existing cluster at that
address; a task lost with a dead worker is recomputed by the scheduler and its
rows are written once, when its result arrives.
"""

import csv
import json
import math
import os
import time

from nsvctl.progress import progress_bar

from .campaign import evaluate_batch

__all__ = ["EXECUTORS", "run_campaign", "read_journal", "journal_path", "pending_batches",
           "write_csv"]

EXECUTORS = ("serial", "processes", "dask")


def journal_path(campaign, out):
    """Path of the campaign's JSON Lines journal in folder ``out``."""
    return os.path.join(out, f"{campaign.name}.jsonl")


def read_journal(path):
    """Rows already in a journal (a last line cut by an interruption is ignored).

    A case found twice (never written so by nsvctl) keeps its first row.
    """
    rows = {}
    if not os.path.exists(path):
        return rows
    with open(path) as fh:
        for line in fh:
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            rows.setdefault(row["index"], row)
    return rows


def pending_batches(campaign, done):
    """Index batches of the cases not in ``done``, ``campaign.batch_size`` each."""
    todo = [i for i in range(campaign.cases) if i not in done]
    size = campaign.batch_size
    return [todo[k:k + size] for k in range(0, len(todo), size)]


def _serial(campaign, batches, workers, scheduler):
    for batch in batches:
        yield evaluate_batch(campaign, batch)


def _processes(campaign, batches, workers, scheduler):
    from concurrent.futures import ProcessPoolExecutor, as_completed
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(evaluate_batch, campaign, b) for b in batches]
        for fut in as_completed(futures):
            yield fut.result()


def _dask(campaign, batches, workers, scheduler):
    from distributed import Client, LocalCluster, as_completed
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        futures = client.map(evaluate_batch, [campaign] * len(batches), batches, pure=False)
        for _, rows in as_completed(futures, with_results=True):
            yield rows
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


_RUNNERS = {"serial": _serial, "processes": _processes, "dask": _dask}


def run_campaign(campaign, out, *, executor="processes", workers=None, scheduler=None,
                 resume=False, progress=True):
    """Run every case of a campaign (or, with ``resume``, every missing one).

    Parameters
    ----------
    campaign : Campaign
    out : str
        Output folder (journal, CSV).
    executor : {"processes", "serial", "dask"}
        Where the tasks run; ``scheduler`` implies ``"dask"``.
    workers : int, optional
        Processes / local Dask workers (default: all cores).
    scheduler : str, optional
        Address of an existing Dask scheduler, e.g. ``"tcp://host:8786"``.
    resume : bool
        Keep the journal's rows and run only the missing cases.  Without it an
        existing journal is an error (nothing is overwritten by accident).
    progress : bool
        Progress bar with rate and ETA.

    Returns
    -------
    list of dict
        All rows, sorted by case index.
    """
    if scheduler is not None:
        executor = "dask"
    if executor not in EXECUTORS:
        raise ValueError(f"executor={executor!r}: must be one of {EXECUTORS}")
    workers = os.cpu_count() if workers is None else workers
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers={workers!r}: must be an integer >= 1")
    os.makedirs(out, exist_ok=True)
    path = journal_path(campaign, out)
    if os.path.exists(path) and not resume:
        raise ValueError(f"{path} exists: pass resume=True (--resume) to continue it, or "
                         "choose another output folder")
    done = read_journal(path)
    batches = pending_batches(campaign, done)
    bar = progress_bar(sum(map(len, batches)), progress, f"campaign {campaign.name}", "case")
    start = time.perf_counter()
    with open(path, "a") as journal:
        for rows in _RUNNERS[executor](campaign, batches, workers, scheduler):
            for row in rows:
                if row["index"] in done:
                    continue
                done[row["index"]] = row
                journal.write(json.dumps(row, default=_json_default) + "\n")
            journal.flush()
            os.fsync(journal.fileno())
            bar.update(len(rows))
    bar.close()
    rows = [done[i] for i in sorted(done)]
    write_csv(rows, os.path.join(out, f"{campaign.name}.csv"))
    if progress:
        elapsed = time.perf_counter() - start
        print(f"{len(batches)} tasks on {executor} in {elapsed:.1f} s")
    return rows


def _json_default(value):
    if hasattr(value, "item"):
        return value.item()
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(f"cannot store {value!r} in the journal")


def write_csv(rows, path):
    """All rows as one CSV table (columns: the union of the rows' keys, index first)."""
    columns = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v)
                             for k, v in row.items()})
    return path
