"""Benchmark: the loop compiler against a hand-wired engine and python-control's evaluation.

The hand-wired engine of ``--baseline`` and python-control's own evaluation, on the §5
cascade and on a loop a user assembles.

Run from a git checkout of nsvctl (the baseline is checked out from its history)::

    python benchmarks/bench_engine.py [--pairs 7] [--skip-cold] [--baseline 848895b]

What it prints, all measured in this one run on this machine, CPU time
(``time.process_time``) and medians over interleaved pairs (the machines are
shared and noisy):

1. compilation: a subprocess on empty caches (``NUMBA_CACHE_DIR`` and
   ``NSVCTL_CACHE_DIR`` new temporary folders) compiles the scenario cascade,
   the user-assembled loop of ``examples/custom_loop.py`` and a generic §3
   loop with the user's njit F, G, on the linked tier (the first of them pays
   for nsvctl's tables, once per install) and then the fused one; a second
   subprocess on the same caches builds them again;
2. per Euler step, 30 s of the §5 scenario at dt = 1e-3 s, in interleaved
   triples of worker processes: the baseline (the hand-wired engine of
   ``--baseline``, checked out into a temporary worktree) and this tree's fused
   and linked tiers, with every signal recorded and with metrics only (a
   one-case batch);
3. against python-control's evaluation of the same loops (``engine="blocks"``,
   short horizon, per step), both tiers: the scenario cascade and the
   user-assembled loop;
4. 30 s at dt = 1e-4 s, and batch throughput on 1 and 2 threads.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

WORKER = r"""
import json, sys, time
try:
    from nsvctl.studies.scenario import Scenario
    from nsvctl.studies.study import simulate_cascade
except ImportError:                                     # a baseline's flat modules
    from nsvctl.scenario import Scenario
    from nsvctl.study import simulate_cascade
sc = Scenario(T=30.0)
try:
    from nsvctl.engine.batch import CaseBatch, simulate_batch
    tier = sys.argv[1]                                  # this tree: the tier asked for
    try:
        from nsvctl.studies.scenario_batch import scenario_batch
    except ImportError:      # a tree from before the batch of scenarios moved to the studies
        scenario_batch = CaseBatch.from_scenarios
    batch = scenario_batch([sc])
    sys.path.insert(0, sys.argv[2])
    from tiers import metrics_on_tier
    ONLY = lambda sc: metrics_on_tier(batch, tier)
    FULL = lambda sc: simulate_cascade(sc, engine=tier)
except ImportError:                                     # the baseline's hand-wired engine
    from nsvctl.engine import CaseBatch, simulate_batch
    batch = CaseBatch.from_scenarios([sc])
    FULL = lambda sc: simulate_cascade(sc, engine="fast")
    ONLY = lambda sc: simulate_batch(batch, metrics_only=True, threads=1)
for f in (FULL, ONLY):
    f(sc)                                               # compile or load, first touch
print("ready", flush=True)
for line in sys.stdin:
    f = FULL if line.strip() == "full" else ONLY
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        f(sc)
        best = min(best, time.process_time() - start)
    print(json.dumps(best / 30000 * 1e6), flush=True)
"""

COMPILE_PROBE = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
t0 = time.perf_counter()
import numba, numpy as np, nsvctl
from nsvctl.engine import codegen
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import scenario_system
import custom_loop
t1 = time.perf_counter()

@numba.njit
def F(x):
    return np.array([-x[0] + x[1] ** 2, -np.sin(x[1])])

@numba.njit
def G(x):
    return np.array([[1.0 + 0.1 * np.cos(x[0]), 0.0], [0.0, 2.0]])

loops = {"scenario cascade": scenario_system(Scenario(T=0.01)),
         "user-assembled loop": custom_loop.custom_loop(Scenario(T=0.01)),
         "generic loop (njit F, G)": nsvctl.tsm_loop(2, F, G, nsvctl.LoopGains(),
                                                     nsvctl.SaturationLimits(2.0, -2.0))}
out = {"import": t1 - t0}
for tier in ("linked", "fused"):       # linked first: it compiles nsvctl's tables, once
    for name, loop in loops.items():
        start = time.perf_counter()
        compiled = codegen.compile_system(loop, tier=tier)
        compiled.ensure_compiled()
        stats = compiled.module.integrate.stats
        out[f"{name} ({tier})"] = [time.perf_counter() - start, sum(stats.cache_hits.values()),
                                   sum(stats.cache_misses.values())]
start = time.perf_counter()
codegen.compile_system(loops["scenario cascade"], tier="fused").ensure_compiled("serial")
out["scenario cascade, fused batch runner"] = [time.perf_counter() - start, 0, 0]
print(json.dumps(out))
"""


class Worker:
    """A process that measures the per-step CPU time of one nsvctl tree on request."""

    def __init__(self, tree, env, tier="fused"):
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WORKER, tier, str(ROOT / "benchmarks")],
            cwd=tempfile.gettempdir(),
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env={**env, "PYTHONPATH": str(tree)},
        )
        line = self.proc.stdout.readline()
        if line.strip() != "ready":
            raise RuntimeError(f"worker for {tree} failed to start")

    def measure(self, what):
        self.proc.stdin.write(what + "\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def compilation(skip_cold):
    print("== compilation (subprocesses; seconds, numba cache hits/misses of the integrator) ==")
    with tempfile.TemporaryDirectory() as cache:
        env = {
            **os.environ,
            "NUMBA_CACHE_DIR": os.path.join(cache, "numba"),
            "NSVCTL_CACHE_DIR": os.path.join(cache, "nsvctl"),
            "PYTHONWARNINGS": "ignore",
        }
        if skip_cold:
            env = {**os.environ, "PYTHONWARNINGS": "ignore"}
        runs = ["cached"] if skip_cold else ["cold (empty caches)", "second process"]
        for label in runs:
            out = subprocess.run(
                [sys.executable, "-c", COMPILE_PROBE, str(ROOT / "examples")],
                capture_output=True,
                text=True,
                check=True,
                env=env,
            )
            result = json.loads(out.stdout)
            print(label + ":")
            for k, v in result.items():
                print(
                    f"  {k:36s} {v[0]:5.1f} s ({v[1]}/{v[2]})"
                    if isinstance(v, list)
                    else f"  {k:36s} {v:5.1f} s"
                )


def per_step_against_baseline(baseline, pairs):
    print(
        f"\n== per Euler step, 30 s §5 scenario, dt = 1e-3 s: baseline {baseline} (hand-wired "
        "engine) and this tree, interleaved pairs, CPU us/step (best of 3 per sample) =="
    )
    tree = pathlib.Path(tempfile.mkdtemp(prefix="nsvctl-baseline-"))
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f", str(tree), baseline],
        check=True,
        capture_output=True,
    )
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    try:
        workers = {
            "baseline": Worker(tree, env),
            "fused": Worker(ROOT, env, "fused"),
            "linked": Worker(ROOT, env, "linked"),
        }
        for what in ("full", "metrics"):
            samples = {k: [] for k in workers}
            for _ in range(pairs):
                for name, worker in workers.items():
                    samples[name].append(worker.measure(what))
            med = {k: statistics.median(v) for k, v in samples.items()}
            label = "all signals recorded" if what == "full" else "metrics only (batch)"
            print(
                f"{label:22s} baseline {med['baseline']:6.3f} us/step, fused "
                f"{med['fused']:6.3f} ({med['fused'] / med['baseline']:4.2f}x), linked "
                f"{med['linked']:6.3f} ({med['linked'] / med['baseline']:4.2f}x)"
            )
        for worker in workers.values():
            worker.close()
    finally:
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
            capture_output=True,
        )


def _cpu(f, repeats=3):
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        f()
        best = min(best, time.process_time() - start)
    return best


def against_python_control(pairs):
    sys.path.insert(0, str(ROOT / "examples"))
    import custom_loop
    import nsvctl
    from nsvctl.studies.scenario import Scenario
    from nsvctl.studies.study import cascade_initial_state, scenario_system

    print(
        "\n== against python-control's evaluation of the same loop (engine='blocks'), "
        "Euler, dt = 1e-3 s, CPU us/step, medians of interleaved pairs =="
    )
    for label, build in (
        ("scenario cascade", scenario_system),
        ("user-assembled loop", custom_loop.custom_loop),
    ):
        short, long_ = Scenario(T=0.1), Scenario(T=30.0)
        runs = {}
        for name, sc, engine in (
            ("blocks", short, "blocks"),
            ("fused", long_, "fused"),
            ("linked", long_, "linked"),
        ):
            loop = build(sc)
            x0 = cascade_initial_state(loop, sc.initial_state)
            runs[name] = (
                lambda loop=loop, sc=sc, x0=x0, engine=engine: nsvctl.simulate(
                    loop, sc.timepts, 0.0, x0, method="euler", engine=engine
                ),
                sc.timepts.size - 1,
            )
        runs["fused"][0]()
        runs["linked"][0]()
        samples = {k: [] for k in runs}
        for _ in range(pairs):
            for name, (run, steps) in runs.items():
                samples[name].append(_cpu(run, 1) / steps * 1e6)
        med = {k: statistics.median(v) for k, v in samples.items()}
        print(
            f"{label:22s} blocks {med['blocks']:9.1f} us/step, fused {med['fused']:6.3f} "
            f"({med['blocks'] / med['fused']:5.0f}x), linked {med['linked']:6.3f} "
            f"({med['blocks'] / med['linked']:5.0f}x)"
        )


def long_runs_and_batches():
    import numpy as np
    from nsvctl.engine.batch import simulate_batch
    from nsvctl.studies.scenario import Scenario
    from nsvctl.studies.scenario_batch import scenario_batch
    from nsvctl.studies.study import simulate_cascade

    print("\n== long runs and batches (compiled, on the tier nsvctl picks) ==")
    for dt in (1e-3, 1e-4):
        sc = Scenario(T=30.0, dt=dt)
        simulate_cascade(sc, signals=["alpha"])
        for label, kw in (("all signals", {}), ("alpha only", {"signals": ["alpha"]})):
            wall = time.perf_counter()
            cpu = _cpu(lambda: simulate_cascade(sc, **kw), 1)
            print(
                f"30 s, dt = {dt:g} s, {label:12s}: {cpu:6.3f} s CPU "
                f"({time.perf_counter() - wall:6.3f} s wall)"
            )
    rng = np.random.default_rng(0)
    cases = [Scenario(T=30.0, eps_F=e, eps_M=m) for e, m in rng.uniform(-0.3, 0.3, (8, 2))]
    batch = scenario_batch(cases)
    for threads in (1, 2):
        simulate_batch(batch, metrics_only=True, threads=threads)
        result = simulate_batch(batch, metrics_only=True, threads=threads)
        print(
            f"batch of 8 x 30 s, metrics only, {threads} thread(s): {result.wall_time:5.2f} s, "
            f"{len(cases) / result.wall_time:5.1f} runs/s, all finite: "
            f"{bool(result.metrics['finite'].all())}"
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=7, help="interleaved pairs per figure")
    parser.add_argument("--skip-cold", action="store_true", help="do not measure a cold compile")
    parser.add_argument(
        "--baseline",
        default="848895b",
        help="git revision of the hand-wired engine (default: %(default)s)",
    )
    args = parser.parse_args()
    import numba
    import numpy
    import control

    print(
        f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; numpy "
        f"{numpy.__version__}, control {control.__version__}, numba {numba.__version__}"
    )
    compilation(args.skip_cold)
    per_step_against_baseline(args.baseline, args.pairs)
    against_python_control(args.pairs)
    long_runs_and_batches()
    print(f"load at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
