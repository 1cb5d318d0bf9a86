"""Figures drawn by a second process: the same files as drawn here, its errors raised in the
caller, and no process left behind when the caller stops or dies."""

import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from nsvctl.studies import figures
from nsvctl.studies.figure_worker import FigureWorker
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import run_scenario

forks = pytest.mark.skipif(
    not sys.platform.startswith("linux") or len(os.sched_getaffinity(0)) < 2,
    reason="the worker process forks (Linux) and needs two cores",
)


@pytest.fixture(scope="module")
def result():
    return run_scenario(Scenario(T=2.0), t_skip=0.5)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as fh:  # a zombie has ended
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:  # reaped since
        return False


@forks
def test_figures_drawn_by_the_worker_are_those_drawn_here_pixel_for_pixel(result, tmp_path):
    import matplotlib.image

    here = figures.save_figures(result, str(tmp_path / "here"))
    assert len(here) == len(figures.FIGURES)
    with FigureWorker() as worker:
        assert worker.pid not in (None, os.getpid())
        worker.submit("a", figures.figure_jobs(result, str(tmp_path / "there")))
        assert list(worker.finish()) == [("a", None)]
    for path in here:
        there = path.replace(f"{os.sep}here{os.sep}", f"{os.sep}there{os.sep}")
        assert np.array_equal(matplotlib.image.imread(path), matplotlib.image.imread(there))


@forks
def test_a_job_s_error_is_raised_in_the_caller_with_its_group(result, tmp_path):
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    with FigureWorker() as worker:
        worker.submit("bad", figures.figure_jobs(result, str(blocked)))
        worker.submit("good", figures.figure_jobs(result, str(tmp_path / "good")))
        done = dict(worker.finish())
    assert isinstance(done["bad"], FileExistsError) and done["bad"].filename == str(blocked)
    assert done["good"] is None and len(os.listdir(tmp_path / "good")) == len(figures.FIGURES)


@forks
def test_closing_at_once_ends_the_worker(result, tmp_path):
    worker = FigureWorker()
    worker.submit("a", figures.figure_jobs(result, str(tmp_path)) * 4)
    pid = worker.pid
    worker.close(wait=False)
    assert not _alive(pid)


def test_without_a_second_process_the_jobs_are_drawn_as_submitted(result, tmp_path):
    worker = FigureWorker(parallel=False)
    assert worker.pid is None
    worker.submit("a", figures.figure_jobs(result, str(tmp_path)))
    assert worker.finished() == [("a", None)] and len(os.listdir(tmp_path)) == len(figures.FIGURES)


def test_with_a_cost_the_dearest_waiting_figure_is_drawn_first(result, tmp_path):
    jobs = figures.figure_jobs(result, str(tmp_path / "a")) + figures.figure_jobs(
        result, str(tmp_path / "b")
    )
    costs = [figures.figure_cost(job) for job in jobs]
    assert costs[:3] == [12, 6, 18]  # attitude, moments, disturbances: the signals drawn
    worker = FigureWorker(parallel=False, cost=figures.figure_cost)
    worker.submit("a", jobs[:3])
    worker.submit("b", jobs[3:])
    paths = sorted((str(p) for p in tmp_path.glob("*/*.png")), key=lambda p: os.stat(p).st_mtime_ns)
    drawn = [os.path.relpath(p, tmp_path) for p in paths]
    assert drawn == [
        os.path.join(group, f"{name}.png")
        for group in "ab"
        for name in ("figure3_disturbance", "figure1_attitude", "figure2_moments")
    ]
    assert worker.finished() == [("a", None), ("b", None)]


@forks
def test_a_worker_whose_parent_dies_ends_by_itself():
    parent = textwrap.dedent("""
        import os
        from nsvctl.studies.figure_worker import FigureWorker
        worker = FigureWorker()
        print(worker.pid, flush=True)
        os._exit(0)  # killed: no clean-up runs
    """)
    out = subprocess.run([sys.executable, "-c", parent], capture_output=True, text=True, check=True)
    pid = int(out.stdout.split()[-1])
    deadline = time.monotonic() + 30
    while _alive(pid):
        assert time.monotonic() < deadline, "the worker outlived its parent"
        time.sleep(0.05)
