"""Figures drawn in a second process while the caller goes on computing.

:class:`FigureWorker` takes groups of :class:`nsvctl.studies.figures.FigureJob`
(the figures of one configuration of ``nsvctl paper``) and says when a group is
written.  On Linux, given two cores, it forks one worker process when it
starts: the worker has matplotlib already imported, draws the jobs it is sent
(the signals each figure draws, not figures) and answers with the paths written
or the exception raised.
The caller keeps at most :data:`SENT` jobs at the worker; the others wait, and
when the caller has nothing else to do (:meth:`FigureWorker.finish`) it draws
them itself, so both cores draw.  Given each job's expected cost, both take the
dearest waiting job first, so that the last ones are the cheapest and the two
processes end close together.  Elsewhere (no ``fork``, one core), or when
asked, every job is drawn in the calling process as it is submitted.

The worker ignores SIGINT: Ctrl-C reaches the caller, whose :meth:`FigureWorker.close` ends
the worker before the caller's half-written folders are removed; a worker whose
parent has gone ends by itself within half a second.
"""

import heapq
import multiprocessing
import os
import pickle
import queue
import signal
import sys
import warnings

from ..interrupts import raise_if_interrupted
from .figures import draw_figure
from .plotting import recycled_figures

__all__ = ["FigureWorker", "SENT"]

SENT = 2
"""Jobs at the worker at a time: one to draw and the next, so that it never waits for the
caller, and the rest left for whichever process is free first."""

_PATIENCE_S = 0.5
"""How often (s) an idle worker checks that its parent is still there."""


def _sendable(exc):
    """``exc`` if it survives pickling, else a RuntimeError saying what it was."""
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")
    return exc


def _serve(jobs, results, parent):
    """The worker: draw each job received until ``None`` or the parent is gone."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with recycled_figures():
        while True:
            try:
                item = jobs.get(timeout=_PATIENCE_S)
            except queue.Empty:
                if os.getppid() != parent:
                    return
                continue
            if item is None:
                return
            key, job = item
            try:
                results.put((key, draw_figure(job), None))
            except Exception as exc:
                results.put((key, None, _sendable(exc)))


class FigureWorker:
    """Draw groups of figure jobs, in a second process where the platform forks.

    Parameters
    ----------
    parallel : bool
        Use a worker process (on Linux, where it forks, and when this process may run
        on two cores or more); otherwise each job is drawn by :meth:`submit` itself.
    cost : callable, optional
        ``cost(job)``: a job's expected drawing time, in any unit.  Waiting jobs go out
        dearest first (ties in the order submitted), so that the last ones drawn are
        the cheapest and the two processes end close together.  Default: in the order
        submitted.

    Notes
    -----
    Use it as a context manager, or call :meth:`close`: the worker process ends
    with it (an error or Ctrl-C in the caller included).
    """

    def __init__(self, parallel=True, cost=None):
        self._cost = cost
        self._waiting = []  # heap of (-cost, order submitted, key, job), not sent
        self._sent = {}  # key -> job, at the worker
        self._left = {}  # group -> jobs not finished
        self._error = {}  # group -> first exception of one of its jobs
        self._finished = []  # (group, exception or None), not yet reported
        self._count = 0
        self._process = None
        if parallel and sys.platform.startswith("linux") and len(os.sched_getaffinity(0)) > 1:
            context = multiprocessing.get_context("fork")  # matplotlib already imported
            self._jobs, self._results = context.Queue(), context.Queue()
            self._process = context.Process(
                target=_serve,
                args=(self._jobs, self._results, os.getpid()),
                name="nsvctl-figures",
                daemon=True,
            )
            self._process.start()

    @property
    def pid(self):
        """The worker process' id; None when jobs are drawn in this process."""
        return None if self._process is None else self._process.pid

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close(wait=exc[0] is None)

    def submit(self, group, jobs):
        """Queue the jobs of ``group`` (a name the caller chooses).

        Parameters
        ----------
        group : hashable
        jobs : list of FigureJob
        """
        self._left[group] = self._left.get(group, 0) + len(jobs)
        for job in jobs:
            self._count += 1
            self._wait((group, self._count), job)
        if self._process is None:
            while self._waiting:
                self._draw_here()
        else:
            self._send()

    def finished(self):
        """The groups whose jobs have all ended since the last call, without waiting.

        Returns
        -------
        list of (group, exception or None)
            Each group once, with the first exception one of its jobs raised.
        """
        self._receive(block=False)
        done, self._finished = self._finished, []
        return done

    def finish(self):
        """Draw every job left, here and at the worker; yield each group as it ends.

        Yields
        ------
        (group, exception or None)
        """
        yield from self.finished()
        while self._left:
            raise_if_interrupted()  # a Ctrl-C that a finalizer of a figure swallowed
            if self._waiting:
                self._draw_here()
                self._receive(block=False)
            else:
                self._receive(block=True)
            yield from self.finished()

    def close(self, wait=True):
        """End the worker: after its current job if ``wait``, else at once.

        Parameters
        ----------
        wait : bool
        """
        process, self._process = self._process, None
        if process is None:
            return
        if wait and process.is_alive():
            self._jobs.put(None)
            process.join(timeout=10)
        if process.is_alive():
            process.terminate()
            process.join()
        for q in (self._jobs, self._results):
            q.cancel_join_thread()  # nothing left to deliver to a process that ended
            q.close()

    def _wait(self, key, job):
        cost = 0.0 if self._cost is None else -float(self._cost(job))
        heapq.heappush(self._waiting, (cost, key[1], key, job))

    def _next(self):
        """The dearest waiting job (the first submitted among equals), as (key, job)."""
        return heapq.heappop(self._waiting)[2:]

    def _draw_here(self):
        key, job = self._next()
        try:
            draw_figure(job)
        except Exception as exc:
            self._ended(key, exc)
        else:
            self._ended(key, None)

    def _send(self):
        while self._process is not None and self._waiting and len(self._sent) < SENT:
            key, job = self._next()
            self._sent[key] = job
            self._jobs.put((key, job))

    def _receive(self, block):
        """Take the worker's answers (waiting for one if ``block``) and send it more."""
        while self._sent:
            try:
                key, _, exc = self._results.get(block=block, timeout=_PATIENCE_S)
            except queue.Empty:
                if self._process.exitcode is not None:  # it died: draw its jobs here
                    warnings.warn(
                        f"the process drawing figures ended (exit code "
                        f"{self._process.exitcode}); drawing them in this one",
                        RuntimeWarning,
                        stacklevel=3,
                    )
                    for key, job in self._sent.items():
                        self._wait(key, job)
                    self._sent.clear()
                    self.close(wait=False)
                    return
                if not block:
                    break
                continue
            del self._sent[key]
            self._ended(key, exc)
            block = False
        self._send()

    def _ended(self, key, exc):
        group = key[0]
        if exc is not None:
            self._error.setdefault(group, exc)
        self._left[group] -= 1
        if not self._left[group]:
            del self._left[group]
            self._finished.append((group, self._error.pop(group, None)))
