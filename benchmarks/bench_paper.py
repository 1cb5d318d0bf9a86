"""Benchmark: warm ``nsvctl paper`` and saving a dt = 1e-4 s run, against another commit.

The earlier commit (default :data:`BEFORE`, the ``main`` branch) is exported
with ``git archive`` into a work folder and run from there (``PYTHONPATH``),
this tree from its install.  Each side runs once first to warm its numba
cache (the old tree compiles in its own folder the first time: a minute or
more, kept for later runs) and its bytecode: both run as a user's Python does,
writing bytecode (:func:`users_python`).  Then the two alternate, ``--pairs`` times, each
run writing a new folder, and the medians of each are printed with their
ratio and the command's wall time against :data:`TARGET_WALL_S`.  Times are
CPU seconds (user + system) of the command and every process it waited for,
so the other work on a shared machine counts less than in wall time; the wall
time is printed too, and the load average before and after, which says how
busy the machine was.  The CPU seconds of the command's own process are
printed apart from those of the process drawing its figures: two idle cores
splitting the work as that run did would need at least the larger of that
and half the total, printed beside the target (the split adapts: the less
loaded the machine, the more the second process draws).

Usage::

    python benchmarks/bench_paper.py [--pairs 3] [--before REV] [--save-dt 1e-4]
    python benchmarks/bench_paper.py --figures-only [--pairs 5] [--instructions]

``--figures-only`` measures the figures apart from the rest of the command: the
twelve figures of ``nsvctl paper``'s four configurations (simulated once, by this tree)
drawn in one process, recycled as the command draws them, by each tree.  With
``--instructions`` it counts the instructions of that drawing instead, under valgrind's
callgrind (one run per tree, about 4 min each): unlike CPU time the count does not move
with the other work of a shared machine, so a change of a few per cent shows.
"""

import argparse
import itertools
import os
import pathlib
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: The commit measured as "before".
BEFORE = "main"
#: The wall time a warm ``nsvctl paper`` with figures aims at on a 2-core machine (issue 29).
TARGET_WALL_S = 5.0

# The command line in this process, and the CPU seconds of this process alone.
_PAPER = """
import resource, sys
from nsvctl.cli import main
code = main(sys.argv[1:])
own = resource.getrusage(resource.RUSAGE_SELF)
print(own.ru_utime + own.ru_stime)
sys.exit(code)
"""

# Simulates one dt = 1e-4 s run and prints the CPU seconds that save() takes
# (the defaults of the tree it runs in: files and figures).
_SAVE = """
import sys, tempfile, time
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import run_scenario
result = run_scenario(Scenario(dt=float(sys.argv[1])))
start = time.process_time()
result.save(tempfile.mkdtemp())
print(time.process_time() - start)
"""

# Pickles the figure jobs of nsvctl paper's four configurations (run here) for _FIGURES.
_JOBS = """
import pickle, sys, tempfile
from nsvctl.studies.figures import figure_jobs
from nsvctl.studies.paper import run_paper
with tempfile.TemporaryDirectory() as out:
    results = run_paper(out + "/paper", figures=False, verbose=False)
with open(sys.argv[1], "wb") as fh:
    pickle.dump([figure_jobs(r, "figures") for r in results], fh)
"""

# Draws those twelve figures (as nsvctl paper does, recycled, in one process) and prints
# the CPU seconds it took.
_FIGURES = """
import os, pickle, subprocess, sys, time
from nsvctl.studies.figures import draw_figure
from nsvctl.studies.plotting import recycled_figures
with open(sys.argv[1], "rb") as fh:
    configurations = pickle.load(fh)
def callgrind(switch):  # counting on or off, when run under callgrind
    if len(sys.argv) > 3:
        subprocess.run(["callgrind_control", "-i", switch, str(os.getpid())], check=True,
                       capture_output=True)
start = time.process_time()
callgrind("on")
with recycled_figures():
    for k, jobs in enumerate(configurations):
        for job in jobs:
            draw_figure(job._replace(stem=os.path.join(sys.argv[2], str(k), os.path.basename(job.stem))))
callgrind("off")
print(time.process_time() - start)
"""


def export(rev, folder):
    """The nsvctl package of commit ``rev`` in ``folder`` (analysis/ as nsvctl/analysis)."""
    if not (folder / "nsvctl").exists():
        folder.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", rev, "nsvctl", "analysis"],
            check=True,
            capture_output=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
        (folder / "analysis").rename(folder / "nsvctl" / "analysis")
    return folder


def users_python(env):
    """``env`` as a user's Python sees it: one that writes bytecode (this machine's
    shells set ``PYTHONDONTWRITEBYTECODE``, which makes every process compile nsvctl's
    sources again, about 0.1-0.2 s of CPU)."""
    return {
        k: v for k, v in env.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")
    }


def run(args, env, cwd):
    """(CPU s, wall s, stdout) of one child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run(args, env=env, cwd=cwd, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, out.stdout


def instructions(env, jobs, out):
    """Instructions of drawing the figures of ``jobs`` (:data:`_FIGURES`), counted by
    callgrind from the first figure to the last (the imports are run, not counted)."""
    counted = os.path.join(out, f"callgrind{os.getpid()}.{time.monotonic_ns()}")
    folder = counted + ".figures"
    command = ["valgrind", "--tool=callgrind", "--instr-atstart=no"]
    command += [f"--callgrind-out-file={counted}", sys.executable, "-c", _FIGURES]
    run(command + [jobs, folder, "count"], {**env, "PYTHONHASHSEED": "0"}, out)
    with open(counted) as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("totals:"))


def compare(label, sides, pairs, measure):
    """Run ``measure(side)`` once per side to warm up, then ``pairs`` interleaved pairs."""
    for env in sides.values():
        measure(env)
    samples = {name: [] for name in sides}
    for _ in range(pairs):
        for name, env in sides.items():
            samples[name].append(measure(env))
    print(f"\n{label}")
    medians = {}
    for name, values in samples.items():
        medians[name] = [statistics.median(v[k] for v in values) for k in range(len(values[0]))]
        cells = ", ".join(f"{m:.2f}" for m in medians[name])
        print(
            f"  {name:7s} median {cells}   (samples: {[tuple(round(x, 2) for x in v) for v in values]})"
        )
    ratios = ", ".join(f"{b / a:.2f}x" for b, a in zip(medians["before"], medians["after"]))
    print(f"  before / after: {ratios}")
    return medians


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--pairs", type=int, default=3, help="interleaved pairs (default: 3)")
    parser.add_argument("--before", default=BEFORE, help=f"earlier commit (default: {BEFORE})")
    parser.add_argument(
        "--save-dt",
        type=float,
        default=1e-4,
        help="step of the saving benchmark (s, default: 1e-4; 0 = skip it)",
    )
    parser.add_argument(
        "--workdir",
        default=os.path.join(tempfile.gettempdir(), "nsvctl-bench-paper"),
        help="where the earlier commit is exported (kept for later runs)",
    )
    parser.add_argument(
        "--figures-only",
        action="store_true",
        help="measure only the twelve figures drawn in one process (CPU s), not the command",
    )
    parser.add_argument(
        "--instructions",
        action="store_true",
        help="with --figures-only: count the drawing's instructions (valgrind) instead",
    )
    args = parser.parse_args(argv)
    if args.instructions and not args.figures_only:
        parser.error("--instructions: counts the figures' drawing; give --figures-only too")
    if args.instructions and not (shutil.which("valgrind") and shutil.which("callgrind_control")):
        parser.error("--instructions: needs valgrind and callgrind_control on the PATH")
    rev = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", args.before],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.strip()
    old = export(rev, pathlib.Path(args.workdir) / rev)
    base = {k: v for k, v in users_python(os.environ).items() if k != "PYTHONPATH"}
    sides = {"before": {**base, "PYTHONPATH": str(old)}, "after": base}
    out = tempfile.mkdtemp(prefix="bench-paper-")
    print(f"before: {args.before} = {rev} (from {old}); after: this tree ({ROOT})")
    print(
        "load average (1, 5, 15 min) at the start: "
        + ", ".join(f"{x:.1f}" for x in os.getloadavg())
        + f" on {os.cpu_count()} cores"
    )
    runs = itertools.count()
    if args.figures_only:
        jobs = os.path.join(out, "jobs.pickle")
        subprocess.run([sys.executable, "-c", _JOBS, jobs], env=base, cwd=out, check=True)

        def figures(env):
            folder = os.path.join(out, f"figures{next(runs)}")
            return (float(run([sys.executable, "-c", _FIGURES, jobs, folder], env, out)[2]),)

        if args.instructions:
            counts = {name: instructions(env, jobs, out) for name, env in sides.items()}
            print("\nthe twelve figures in one process: instructions (callgrind, G)")
            for name, count in counts.items():
                print(f"  {name:7s} {count / 1e9:.3f}")
            print(f"  before / after: {counts['before'] / counts['after']:.3f}x")
            return
        compare("the twelve figures in one process: CPU s", sides, args.pairs, figures)
        print(
            "load average (1, 5, 15 min) at the end: "
            + ", ".join(f"{x:.1f}" for x in os.getloadavg())
        )
        return

    def paper(env):
        folder = os.path.join(out, f"run{next(runs)}")  # paper refuses to overwrite
        command = [sys.executable, "-c", _PAPER, "paper", "--out", folder, "--no-progress"]
        cpu, wall, stdout = run(command, env, out)
        return cpu, wall, float(stdout.split()[-1])

    medians = compare(
        "warm `nsvctl paper` (4 configurations, figures): CPU s, wall s, CPU s of its own process",
        sides,
        args.pairs,
        paper,
    )
    cpu, wall, own = medians["after"]
    print(
        f"  measured / target: {wall:.2f} s / {TARGET_WALL_S:g} s of wall "
        f"({wall / TARGET_WALL_S:.2f}x; CPU {cpu:.2f} s, of which its own process "
        f"{own:.2f} s: split so, at least {max(own, cpu / 2):.2f} s of wall on two idle cores)"
    )
    print(
        "load average (1, 5, 15 min) at the end: " + ", ".join(f"{x:.1f}" for x in os.getloadavg())
    )
    if args.save_dt > 0:

        def save(env):
            return (float(run([sys.executable, "-c", _SAVE, str(args.save_dt)], env, out)[2]),)

        compare(
            f"ScenarioResult.save() of one dt = {args.save_dt:g} s run (defaults of each "
            "tree): CPU s",
            sides,
            args.pairs,
            save,
        )


if __name__ == "__main__":
    main()
