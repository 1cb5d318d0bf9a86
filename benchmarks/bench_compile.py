"""Benchmark: what a new loop costs before its first result, and what each step costs, per tier.

    python benchmarks/bench_compile.py [--pairs 5] [--skip-cold] [--skip-commands]
        [--first-result-only] [--cold-paper-only] [--per-step-only] [--against REV]

Everything is measured in this one run on this machine, as a user meets it, in CPU time
(``time.process_time`` inside a process, ``RUSAGE_CHILDREN`` for whole subprocesses) with
medians over interleaved pairs (the machines are shared and noisy):

0. **the first-result row of issue 30**: the README's §3 loop as a user meets it, in
   ``python -c`` processes, medians of interleaved samples: right after install (every
   cache empty: a new ``NSVCTL_CACHE_DIR`` and ``NUMBA_CACHE_DIR``, and a copy of the
   package without its bytecode, which Python writes as a user's does, :func:`installed`)
   and, in the same caches once nsvctl's once-per-install compiles are done (one run on
   the linked tier), a new structure (its F another function), and one more with numba's
   cache folder grown to :data:`GROWN_FILES` files (as after about a thousand structures;
   :func:`grow_cache`).  Each is the CPU from after the imports to the first result
   against its target (the issue's quantity: its baselines are of it), with the tier
   ``engine="auto"`` ran (interpreted, linked, fused), and the CPU of the whole process
   (Python's start and the imports, ``import control`` about 1.3 s, included) beside it;
   with ``--against REV`` the same samples interleaved with a ``git archive`` of REV, so
   the ratio says what the change since REV bought;
1. **once per install**: nsvctl's own compiled parts (the runner of linked loops, the
   paper's and the NSV's block functions), each in a subprocess with empty caches;
2. **first result of a new structure**: one subprocess per loop with an empty loop cache
   (a new ``NSVCTL_CACHE_DIR`` holding only nsvctl's table functions, each compiled;
   nsvctl's own numba caches warm, as after any first use),
   CPU seconds from after the imports to the first result, on the linked tier (the
   default for a new structure) and the fused one, with the estimate nsvctl announced;
   then the same in a second process (the cache serves).  Loops: the README's §3 loop
   (F, G written in place), the same with F, G returning arrays, the §5 scenario cascade,
   the winged cone flown by its surfaces;
3. **whole commands** on an empty loop cache, and with every cache empty (as right after
   install): ``nsvctl paper`` and ``nsvctl compare``; ``nsvctl paper`` with every cache
   empty is issue 30's cold-command row, the CPU of all its processes (the tables' second
   process, the figure worker) against its target (alone with ``--cold-paper-only``,
   ``--pairs`` interleaved samples, ``--against REV`` beside a ``git archive`` of REV);
4. **per Euler step**, the README's §3 loop against a minimal hand-written numba loop of
   the same equations written here from nsvctl's kernels (recording the three outputs,
   and recording nothing), the linked and fused tiers, F, G returning arrays; the §5
   cascade against the hand loop of ``benchmarks/hand_cascade.py`` (nsvctl's kernels, its
   numbers from the scenario's objects), recording every signal (``simulate_cascade``) and
   metrics only (the one-case batch), on both tiers; the hand loop must agree with the
   fused tier to 1e-9.

The winged cone flown by its surfaces against flown by its moments per step is
``benchmarks/bench_winged_cone.py``; cases per second of the paper campaign, serial and on
2 processes, ``benchmarks/bench_campaign.py``; python-control's evaluation against the
compiled loops, ``benchmarks/bench_engine.py``.
"""

import argparse
import contextlib
import json
import os
import pathlib
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from bench_paper import export, users_python

ROOT = pathlib.Path(__file__).resolve().parents[1]

LOOP = r"""
import numpy as np, numba, control, nsvctl

@numba.njit
def F(x, out):
    out[0] = -np.sin(x[0])

@numba.njit
def G(x, out):
    out[0, 0] = 2.0 + np.cos(x[0])

@numba.njit
def F_array(x):
    return np.array([-np.sin(x[0])])

@numba.njit
def G_array(x):
    return np.array([[2.0 + np.cos(x[0])]])

def readme_loop(F, G):
    gains = nsvctl.LoopGains.from_values(K=20, Lambda=1.0, Gamma=0.5, M=10, W=0.5, theta=0.5,
                                         B=3, L=0.5)
    limits = nsvctl.SaturationLimits(upper=1.5, lower=-1.0)
    blocks = [nsvctl.affine_plant(1, F, G),
              nsvctl.saturation(1, limits, inputs="v", outputs="u"),
              nsvctl.tsm_observer(1, F, G, gains.observer),
              nsvctl.auxiliary_system(1, G, gains.auxiliary, limits=limits),
              nsvctl.tsm_law(1, F, G, gains.law)]
    return control.interconnect(blocks, inplist=["yd[0]", "dyd[0]", "d[0]"],
                                outlist=["x[0]", "u[0]", "Dhat[0]"],
                                inputs=["yd", "dyd", "d"], outputs=["x", "u", "Dhat"],
                                check_unused=False)

def readme_run(loop, engine, T=10.0, signals=None):
    t = nsvctl.time_grid(T, 1e-3)
    U = np.vstack([0.5 * np.sin(t), 0.5 * np.cos(t), 0.3 + 0.2 * np.sin(2 * t)])
    X0 = nsvctl.initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0})
    return nsvctl.simulate(loop, t, U, X0, method="euler", engine=engine, signals=signals)
"""

FIRST = (
    LOOP
    + r"""
import sys, time, logging, warnings
warnings.simplefilter("ignore", UserWarning)       # python-control's unused-signal notes
notes = []
class Keep(logging.Handler):
    def emit(self, record):
        notes.append(record.getMessage())
logging.getLogger("nsvctl.notices").addHandler(Keep())
logging.getLogger("nsvctl.notices").propagate = False
which, engine = sys.argv[1], sys.argv[2]
start = time.process_time()
if which == "readme":
    readme_run(readme_loop(F, G), engine)
elif which == "readme, F and G return arrays":
    readme_run(readme_loop(F_array, G_array), engine)
elif which == "scenario cascade":
    from nsvctl.studies.study import simulate_cascade
    from nsvctl.studies.scenario import Scenario
    simulate_cascade(Scenario(T=1.0), engine=engine)
elif which == "winged cone, surfaces":
    from nsvctl.vehicles.protocol import vehicle_model
    from nsvctl.studies.scenario import winged_cone_scenario
    from nsvctl.studies.study import simulate_cascade
    simulate_cascade(winged_cone_scenario(T=1.0), "tuned", vehicle_model("winged-cone").options,
                     engine=engine)
import re
announced = sum(float(m) for n in notes for m in re.findall(r"about (\d+(?:\.\d+)?) s", n))
print(time.process_time() - start, announced)
"""
)

STEPS = (
    LOOP
    + r"""
import sys, time, json, warnings
warnings.simplefilter("ignore", UserWarning)
from numba import njit
from nsvctl.blocks.kernels import (observer_injection, observer_estimate, observer_state_derivative,
                            auxiliary_damping, auxiliary_derivative, sliding_variable,
                            tsm_law_sum, saturate)

@njit(error_model="numpy")
def hand_loop(T, U, x, z, xi, record, rec):
    # The README's loop by hand: same kernels, same order, same numbers (gains inlined).
    dt = T[1] - T[0]
    for k in range(T.size):
        yd, dyd, d = U[0, k], U[1, k], U[2, k]
        Fx, Gx = -np.sin(x), 2.0 + np.cos(x)
        injection = observer_injection(z - x, Fx, 20.0, 1.0, 0.5, 5.0, 9.0, 0.01)
        dhat = observer_estimate(injection, Fx)
        damping = auxiliary_damping(xi, abs(Gx), 10.0, 0.5, 0.5, 5.0, 9.0, 0.01)
        s = sliding_variable(z, yd, xi)
        v = -tsm_law_sum(Fx, dyd, dhat, damping, s, 3.0, 0.5, 5.0, 9.0) / Gx
        u = saturate(v, 1.5, -1.0)
        if record:
            rec[0, k], rec[1, k], rec[2, k] = x, u, dhat
        if k == T.size - 1:
            break
        Gu = Gx * u
        x, z, xi = (x + dt * (Fx + Gu + d), z + dt * observer_state_derivative(injection, Gu),
                    xi + dt * auxiliary_derivative(damping, Gx * (u - v)))
    return x

from nsvctl.studies.study import simulate_cascade
from nsvctl.studies.scenario import Scenario
t = nsvctl.time_grid(30.0, 1e-3)
U = np.vstack([0.5 * np.sin(t), 0.5 * np.cos(t), 0.3 + 0.2 * np.sin(2 * t)])
rec = np.empty((3, t.size))
loops = {"in place": readme_loop(F, G), "arrays": readme_loop(F_array, G_array)}
cases = {
    "hand loop, recording": lambda: hand_loop(t, U, 1.0, 1.0, 0.0, True, rec),
    "hand loop, nothing recorded": lambda: hand_loop(t, U, 1.0, 1.0, 0.0, False, rec),
    "linked, recording": lambda: readme_run(loops["in place"], "linked", 30.0),
    "linked, nothing recorded": lambda: readme_run(loops["in place"], "linked", 30.0, ()),
    "fused, recording": lambda: readme_run(loops["in place"], "fused", 30.0),
    "fused, nothing recorded": lambda: readme_run(loops["in place"], "fused", 30.0, ()),
    "fused, F and G return arrays": lambda: readme_run(loops["arrays"], "fused", 30.0),
    "linked, F and G return arrays": lambda: readme_run(loops["arrays"], "linked", 30.0),
}

# The §5 cascade: the hand loop of benchmarks/hand_cascade.py, the tiers recording all
# signals (simulate_cascade) and metrics only (the one-case batch, on the tier asked).
from nsvctl.engine.batch import CaseBatch, simulate_batch
try:
    from nsvctl.studies.scenario_batch import scenario_batch
except ImportError:          # a tree from before the batch of scenarios moved to the studies
    scenario_batch = CaseBatch.from_scenarios
sys.path.insert(0, sys.argv[1])
from hand_cascade import run_hand_cascade
from tiers import metrics_on_tier

scenario = Scenario(T=30.0)
one_case = scenario_batch([scenario])
for tier in ("linked", "fused"):
    cases[f"cascade {tier}, recording"] = (
        lambda tier=tier: simulate_cascade(scenario, engine=tier))
    cases[f"cascade {tier}, metrics only"] = (
        lambda tier=tier: metrics_on_tier(one_case, tier))
cases["cascade hand loop, recording"] = lambda: run_hand_cascade(scenario)
cases["cascade hand loop, metrics only"] = (
    lambda: run_hand_cascade(scenario, record=False, metrics=True))
for f in cases.values():
    f()
compiled = readme_run(loops["in place"], "fused", 30.0)
hand_loop(t, U, 1.0, 1.0, 0.0, True, rec)
fused = simulate_cascade(scenario, engine="fused")
reference = np.vstack([fused.outputs, fused.states])
hand_records, _ = run_hand_cascade(scenario)
size = np.max(np.abs(reference), axis=1)
signal_difference = np.max(np.abs(hand_records - reference), axis=1) / np.where(size > 0, size, 1)
_, hand_metrics = run_hand_cascade(scenario, record=False, metrics=True)
batch_metrics = metrics_on_tier(one_case, "fused").metrics
metric_difference = max(abs(v - float(batch_metrics[k][0])) / max(abs(float(batch_metrics[k][0])),
                                                                  1e-300)
                        for k, v in hand_metrics.items() if k != "finite")
print(json.dumps({"agree": float(np.max(np.abs(compiled.outputs - rec))),
                  "cascade signals": float(np.max(signal_difference)),
                  "cascade metrics": float(metric_difference)}), flush=True)
for line in sys.stdin:
    f = cases[line.strip()]
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        f()
        best = min(best, time.process_time() - start)
    print(json.dumps(best / (t.size - 1) * 1e6), flush=True)
"""
)


#: The README's §3 loop, its F scaled by ``sys.argv[1]`` (a new structure per scale: the
#: scale is a constant of F's code), on the engine ``sys.argv[2]``, the whole process.
README_PROCESS = (
    LOOP.replace("out[0] = -np.sin(x[0])", "out[0] = -SCALE * np.sin(x[0])")
    + r"""
import time, warnings
warnings.simplefilter("ignore", UserWarning)       # python-control's unused-signal notes
start = time.process_time()
loop = readme_loop(F, G)
readme_run(loop, sys.argv[2])
cpu = time.process_time() - start
from nsvctl.engine import codegen
try:
    from nsvctl.engine import interpreted
    ran = ["interpreted"] if interpreted._SPENT else []
except ImportError:  # a tree from before the interpreted tier
    ran = []
ran += [tier for (_, tier) in codegen.prepared(codegen.with_compiled_leaves(loop)).loops]
print(cpu, "+".join(ran))
"""
)

#: The files in numba's cache folder of the compile cache after a user has compiled about a
#: thousand loop structures (each leaves an index, its machine code and a lock per module).
GROWN_FILES = 5000


def grow_cache(numba_cache, files=GROWN_FILES):
    """Pad numba's cache folder under ``numba_cache`` (the one holding nsvctl's generated
    modules) to ``files`` files named as the modules of other loops would leave them; no
    process asks for them (their hashes are of no module), so only their number counts."""
    folder = next(pathlib.Path(numba_cache).rglob("nsvctl_table_*.nbi")).parent
    have = len(os.listdir(folder))
    for k in range(max(0, files - have) // 3):
        stem = f"nsvctl_model_{k:024x}"
        for name in (f"{stem}.model-13.py311.nbi", f"{stem}.model-13.py311.1.nbc", f"{stem}.lock"):
            (folder / name).touch()


#: The first-result row of issue 30: (what, target in CPU s).
FIRST_RESULT_TARGETS = {
    "right after install (every cache empty)": 3.0,
    "after nsvctl's once-per-install compiles, a new structure": 1.0,
    f"the same, numba's cache folder grown to {GROWN_FILES} files": 1.0,
}


def installed(tree, folder):
    """The package of ``tree`` copied into ``folder`` as an install leaves it: without the
    bytecode Python writes on a first import (``__pycache__``), ``analysis/`` as
    ``nsvctl/analysis``; returns ``folder``."""
    tree, folder = pathlib.Path(tree), pathlib.Path(folder)
    skip = shutil.ignore_patterns("__pycache__")
    shutil.copytree(tree / "nsvctl", folder / "nsvctl", ignore=skip)
    if (tree / "analysis").is_dir():  # this tree; an exported one has it inside already
        shutil.copytree(tree / "analysis", folder / "nsvctl" / "analysis", ignore=skip)
    return folder


def _readme_process(tree, scale, engine, env):
    code = "import sys\nSCALE = " + repr(scale) + "\n" + README_PROCESS
    env = {
        **env,
        "PYTHONPATH": os.pathsep.join([str(tree), env.get("PYTHONPATH", "")]),
        "NSVCTL_NOTICES": "0",
    }
    cpu, out = child_cpu([sys.executable, "-c", code, str(scale), engine], env, cwd=tree)
    after_imports, tier = out.split()
    return cpu, float(after_imports), tier


@contextlib.contextmanager
def _trees(against):
    """``{name: folder}`` of the trees a row measures: this one and, with ``against`` (a
    git revision), that revision's package (:func:`bench_paper.export`, removed
    afterwards)."""
    trees = {"this tree": ROOT}
    with tempfile.TemporaryDirectory() as other:
        if against:  # analysis/ inside the package, so nothing comes from this tree
            trees[against] = export(against, pathlib.Path(other))
        yield trees


def first_result_row(pairs, against):
    """The issue's first-result row, measured / target; with ``against`` (a git revision)
    the same interleaved with that revision's tree."""
    print(
        "== first result of the README's §3 loop, CPU s of the whole process (medians of "
        f"{pairs} interleaved samples; a fresh copy of the package per sample, bytecode "
        "written as by a user's Python), measured / target ==",
        flush=True,
    )
    with _trees(against) as trees:
        samples = {(tree, what): [] for tree in trees for what in FIRST_RESULT_TARGETS}
        imported = {key: [] for key in samples}  # CPU s from after the imports
        tiers = {key: set() for key in samples}  # the tiers engine="auto" ran
        for k in range(pairs):
            for tree, folder in trees.items():
                with (
                    tempfile.TemporaryDirectory() as cache,
                    tempfile.TemporaryDirectory() as numba_cache,
                    tempfile.TemporaryDirectory() as install,
                ):
                    package = installed(folder, install)
                    env = {
                        **users_python(os.environ),
                        "NSVCTL_CACHE_DIR": cache,
                        "NUMBA_CACHE_DIR": numba_cache,
                    }
                    cold, after, grown = FIRST_RESULT_TARGETS
                    for what, scale in (
                        (cold, 1.0 + k),
                        (None, 2.5 + k),
                        (after, 4.0 + k),
                        (grown, 5.5 + k),
                    ):
                        if what == grown:
                            grow_cache(numba_cache)
                        whole, run, tier = _readme_process(
                            package, scale, "linked" if what is None else "auto", env
                        )
                        if what is not None:  # (None: the once-per-install compiles)
                            samples[(tree, what)].append(whole)
                            imported[(tree, what)].append(run)
                            tiers[(tree, what)].add(tier)
        for what, target in FIRST_RESULT_TARGETS.items():
            # The quantity is the CPU from the call to the first result: its
            # baselines (7.3-8.3 s, 1.0-1.1 s once cached) are of that, below the imports
            # alone.  The whole process is printed beside it.
            for label, measured, verdict in (
                (f"{what} (after the imports)", imported, ("met", "not met")),
                ("  the whole process (Python, the imports)", samples, ("under", "over")),
            ):
                here = statistics.median(measured[("this tree", what)])
                line = (
                    f"{label:76s}: {here:5.2f} s / target <= {target:.0f} s "
                    f"({verdict[here > target]}; samples "
                    f"{', '.join(f'{v:.2f}' for v in measured[('this tree', what)])}; "
                    f"{'/'.join(sorted(tiers[('this tree', what)]))})"
                )
                if against:
                    there = statistics.median(measured[(against, what)])
                    line += f"; {against}: {there:5.2f} s, ratio {here / there:.2f}"
                print(line, flush=True)


#: The cold-command row of issue 30: ``nsvctl paper`` with every cache empty, CPU s of all
#: its processes (the tables' second process and the figure worker included).
COLD_PAPER_TARGET = 30.0


def _cold_paper(tree):
    """(CPU s of ``nsvctl paper`` and all its processes, wall s), every cache empty (the
    package of ``tree`` :func:`installed` afresh, bytecode written as by a user's Python)."""
    with (
        tempfile.TemporaryDirectory() as cache,
        tempfile.TemporaryDirectory() as numba_cache,
        tempfile.TemporaryDirectory() as out,
        tempfile.TemporaryDirectory() as install,
    ):
        package = installed(tree, install)
        env = {
            **users_python(os.environ),
            "NSVCTL_CACHE_DIR": cache,
            "NUMBA_CACHE_DIR": numba_cache,
            "PYTHONPATH": os.pathsep.join([str(package), os.environ.get("PYTHONPATH", "")]),
        }
        start = time.perf_counter()
        cpu, _ = child_cpu(
            [sys.executable, "-m", "nsvctl", "paper", "--no-progress", "--out", out + "/o"],
            env,
            cwd=package,
        )
        return cpu, time.perf_counter() - start


def cold_paper_row(pairs, against):
    """The issue's cold ``nsvctl paper`` row, measured / target (CPU of every process;
    the wall time and the load beside it); with ``against`` interleaved with that
    revision's tree."""
    print(
        "== nsvctl paper, every cache empty, CPU s of all its processes (medians of "
        f"{pairs} interleaved samples), measured / target ==",
        flush=True,
    )
    with _trees(against) as trees:
        samples = {tree: [] for tree in trees}
        loads = []
        for _ in range(pairs):
            for tree, folder in trees.items():
                samples[tree].append(_cold_paper(folder))
                loads.append(os.getloadavg()[0])
    here = statistics.median(cpu for cpu, _ in samples["this tree"])
    line = (
        f"{'nsvctl paper, every cache empty':34s}: {here:5.1f} s / target <= "
        f"{COLD_PAPER_TARGET:.0f} s ({'met' if here <= COLD_PAPER_TARGET else 'not met'}; "
        f"samples {', '.join(f'{c:.1f} ({w:.0f} s wall)' for c, w in samples['this tree'])})"
    )
    if against:
        there = statistics.median(cpu for cpu, _ in samples[against])
        line += f"; {against}: {there:5.1f} s, ratio {here / there:.2f}"
    print(line, flush=True)
    print(f"{'  load after each sample':34s}: {', '.join(f'{v:.1f}' for v in loads)}", flush=True)


def child_cpu(command, env, cwd=None):
    """(CPU seconds of the whole subprocess, its stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(command, capture_output=True, text=True, env=env, cwd=cwd)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode:
        raise RuntimeError(f"{command}: {out.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, out.stdout


_TABLES = []


def empty_loop_cache(folder):
    """A compile cache in ``folder`` that holds nsvctl's table functions (each compiled
    once per install into the compile cache) and no loop: a copy of one made once per
    benchmark run."""
    if not _TABLES:
        _TABLES.append(tempfile.TemporaryDirectory())
        child_cpu(
            [
                sys.executable,
                "-c",
                "from nsvctl.engine import registry\n"
                "for table in registry.tables():\n"
                "    for unit in table.units:\n        unit.address()",
            ],
            {**os.environ, "NSVCTL_CACHE_DIR": _TABLES[0].name, "NSVCTL_NOTICES": "0"},
        )
    cache = os.path.join(folder, "nsvctl")
    shutil.copytree(_TABLES[0].name, cache)
    return cache


def first_results():
    print(
        "== first result of a new structure (empty loop cache), CPU s after the imports; "
        "announced estimate; then a second process =="
    )
    for which in (
        "readme",
        "readme, F and G return arrays",
        "scenario cascade",
        "winged cone, surfaces",
    ):
        for engine in ("linked", "fused"):
            with tempfile.TemporaryDirectory() as folder:
                env = {**os.environ, "NSVCTL_CACHE_DIR": empty_loop_cache(folder)}
                runs = []
                for _ in range(2):
                    _, out = child_cpu([sys.executable, "-c", FIRST, which, engine], env)
                    runs.append([float(v) for v in out.split()])
            (cold, announced), (warm, _) = runs
            print(
                f"{which:30s} {engine:6s}: {cold:6.1f} s (announced {announced:4.1f} s, "
                f"ratio {cold / announced if announced else float('nan'):4.2f}); "
                f"second process {warm:5.2f} s",
                flush=True,
            )


def whole_commands():
    print(
        "== whole commands, CPU s of the process (and wall): empty loop cache; every cache "
        "empty (as right after install: numba's cache of nsvctl's modules too) =="
    )
    for name, args in (
        ("nsvctl paper", ["paper", "--no-progress"]),
        ("nsvctl compare", ["compare", "--no-progress"]),
    ):
        for caches in ("empty loop cache", "every cache empty"):
            if (name, caches) == ("nsvctl paper", "every cache empty"):
                cpu, wall = _cold_paper(ROOT)  # the row, against its target
                print(
                    f"{name:16s} {caches:18s}: {cpu:6.1f} s CPU, {wall:6.1f} s wall "
                    f"(target <= {COLD_PAPER_TARGET:.0f} s CPU in all processes)",
                    flush=True,
                )
                continue
            with (
                tempfile.TemporaryDirectory() as cache,
                tempfile.TemporaryDirectory() as out,
                tempfile.TemporaryDirectory() as numba_cache,
            ):
                env = {**os.environ, "NSVCTL_CACHE_DIR": cache}
                if caches == "every cache empty":
                    env["NUMBA_CACHE_DIR"] = numba_cache
                else:
                    env["NSVCTL_CACHE_DIR"] = empty_loop_cache(cache)
                start = time.perf_counter()
                cpu, _ = child_cpu(
                    [sys.executable, "-m", "nsvctl", *args, "--out", os.path.join(out, "o")], env
                )
                wall = time.perf_counter() - start
            print(f"{name:16s} {caches:18s}: {cpu:6.1f} s CPU, {wall:6.1f} s wall", flush=True)


ONCE = r"""
import sys, time, nsvctl
from nsvctl.engine import codegen, registry
which = sys.argv[1]
start = time.process_time()
if which == "runner":                   # a block of the user's: no table of nsvctl's
    import numba
    @numba.njit
    def lag(t, x, u, p, dx):
        dx[0] = u[0] - x[0]
    block = nsvctl.compiled_system(lag, None, inputs=["u"], outputs=["y"], states=["y"],
                                   name="lag", feedthrough=False)
    loop = codegen.compile_system(block)
    start = time.process_time()          # the runner alone, not the block
    loop.ensure_compiled("single")
    print(time.process_time() - start)
else:                                   # each function of a table of nsvctl's, in order
    each = []
    for unit in registry.table(which).units:
        begin = time.process_time()
        unit.address()
        each.append(time.process_time() - begin)
    print(time.process_time() - start, *each)
"""


def once_per_install():
    print(
        "== nsvctl's own compiled parts, once per install (empty NUMBA_CACHE_DIR), CPU s; "
        "the estimate nsvctl uses =="
    )
    from nsvctl.engine import codegen, registry

    estimates = {
        "runner": codegen.COMPILE_MODEL["interpreter"],
        **{table.key: table.seconds for table in registry.tables()},
    }
    for which, estimate in estimates.items():
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as numba:
            env = {
                **os.environ,
                "NSVCTL_CACHE_DIR": cache,
                "NUMBA_CACHE_DIR": numba,
                "NSVCTL_NOTICES": "0",
            }
            _, out = child_cpu([sys.executable, "-c", ONCE, which], env)
        whole, *each = (float(v) for v in out.split())
        print(f"{which:32s}: {whole:5.1f} s (estimate {estimate:4.1f} s)", flush=True)
        if each:  # each function of a table, the later ones sharing what the earlier compiled
            for unit, seconds in zip(registry.table(which).units, each):
                print(f"  {unit.name:30s}: {seconds:5.2f} s (estimate {unit.seconds:4.2f} s)")


#: The §5 cascade's rows of :func:`per_step`: the hand loop and the two tiers.
CASCADE_ROWS = [
    f"cascade {who}, {what}"
    for who in ("hand loop", "fused", "linked")
    for what in ("recording", "metrics only")
]


def per_step(pairs):
    print(
        "== per Euler step, 30 s at dt = 1e-3 s, CPU us/step (best of 3 per sample), "
        "medians of interleaved samples =="
    )
    worker = subprocess.Popen(
        [sys.executable, "-c", STEPS, str(ROOT / "benchmarks")],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    agree = json.loads(worker.stdout.readline())
    names = [
        "hand loop, recording",
        "hand loop, nothing recorded",
        "linked, recording",
        "linked, nothing recorded",
        "fused, recording",
        "fused, nothing recorded",
        "fused, F and G return arrays",
        "linked, F and G return arrays",
    ] + CASCADE_ROWS
    samples = {n: [] for n in names}
    for _ in range(pairs):
        for n in names:
            worker.stdin.write(n + "\n")
            worker.stdin.flush()
            samples[n].append(json.loads(worker.stdout.readline()))
    worker.stdin.close()
    worker.wait()
    med = {n: statistics.median(v) for n, v in samples.items()}
    print(f"README loop, hand loop vs fused outputs: largest difference {agree['agree']:.3g}")
    print(
        f"§5 cascade, hand loop vs fused: largest difference of a recorded signal "
        f"{agree['cascade signals']:.3g} (of its largest |value|), of a metric "
        f"{agree['cascade metrics']:.3g} (relative)"
    )
    if not max(agree["cascade signals"], agree["cascade metrics"]) <= 1e-9:
        raise AssertionError("the §5 hand loop and the fused tier disagree beyond 1e-9")
    for n in names:
        print(f"{n:32s} {med[n]:7.3f} us/step")
    print(
        f"fused / hand loop:  recording {med['fused, recording'] / med['hand loop, recording']:.2f}, "
        f"nothing recorded {med['fused, nothing recorded'] / med['hand loop, nothing recorded']:.2f}"
    )
    print(
        f"linked / hand loop: recording {med['linked, recording'] / med['hand loop, recording']:.2f}, "
        f"nothing recorded {med['linked, nothing recorded'] / med['hand loop, nothing recorded']:.2f}"
    )
    print(
        f"F, G returning arrays / in place (fused): "
        f"{med['fused, F and G return arrays'] / med['fused, recording']:.2f}"
    )
    for tier in ("fused", "linked"):
        ratios = [
            med[f"cascade {tier}, {what}"] / med[f"cascade hand loop, {what}"]
            for what in ("recording", "metrics only")
        ]
        print(
            f"cascade {tier} / hand loop: recording {ratios[0]:.2f}, metrics only {ratios[1]:.2f}"
        )
    print(
        f"cascade linked / fused: recording "
        f"{med['cascade linked, recording'] / med['cascade fused, recording']:.2f}, "
        f"metrics only "
        f"{med['cascade linked, metrics only'] / med['cascade fused, metrics only']:.2f}"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=5)
    parser.add_argument("--skip-cold", action="store_true")
    parser.add_argument("--skip-commands", action="store_true")
    only = parser.add_mutually_exclusive_group()
    only.add_argument(
        "--first-result-only", action="store_true", help="only the first-result row of issue 30"
    )
    only.add_argument(
        "--per-step-only", action="store_true", help="only the per-step rows (section 4)"
    )
    only.add_argument(
        "--cold-paper-only",
        action="store_true",
        help="only the cold nsvctl paper row of issue 30 (every cache empty, all processes)",
    )
    parser.add_argument(
        "--against",
        metavar="REV",
        help="interleave the first-result and cold paper rows with the tree of git REV",
    )
    args = parser.parse_args()
    if args.against and args.per_step_only:
        parser.error("--against: the per-step rows are of this tree only")
    load = os.getloadavg()[0]
    import numba
    import control

    print(
        f"machine: {os.cpu_count()} cores, load {load:.2f}; numpy {np.__version__}, "
        f"control {control.__version__}, numba {numba.__version__}"
    )
    if args.per_step_only:
        per_step(args.pairs)
        print(f"load at the end: {os.getloadavg()[0]:.2f}")
        return
    if args.cold_paper_only:
        cold_paper_row(args.pairs, args.against)
        print(f"load at the end: {os.getloadavg()[0]:.2f}")
        return
    first_result_row(max(args.pairs, 3), args.against)
    if args.first_result_only:
        return
    if not args.skip_cold:
        once_per_install()
        first_results()
    if not args.skip_commands:
        whole_commands()
    per_step(args.pairs)
    print(f"load at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
