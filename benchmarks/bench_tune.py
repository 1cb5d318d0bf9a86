"""Tuning throughput: trials per second at a stated budget, serial and on local processes.

Tunes the example definitions (``examples/tune_tsm.toml``, ``tune_lqr_aw.toml``:
the §5 scenario, 15 s at dt = 1e-3 s, ε_F, ε_M ∈ ±30 %, 2× disturbances) with a
budget of ``--trials`` × ``--cases`` and one held-out case, into fresh
folders, ``--repeats`` times per executor, and prints the medians of the wall
time and of the CPU time (this process and its worker processes) per run, and
trials per second of wall time.  The compiled-code cache is warmed first.

    python benchmarks/bench_tune.py [--trials 40] [--cases 8] [--workers 2] [--repeats 3]
"""

import argparse
import dataclasses
import os
import resource
import statistics
import tempfile
import time

from nsvctl.analysis.tune import load_tuning, tune

HERE = os.path.dirname(os.path.abspath(__file__))


def _cpu():
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=40)
    parser.add_argument("--cases", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--controllers", nargs="+", default=["tsm", "lqr_aw"])
    args = parser.parse_args()
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    for controller in args.controllers:
        base = load_tuning(os.path.join(HERE, "..", "examples", f"tune_{controller}.toml"))
        campaign = dataclasses.replace(base.campaign, cases=args.cases, batch_size=args.cases)
        definition = dataclasses.replace(
            base, campaign=campaign, trials=args.trials, heldout_cases=1
        )
        warm = dataclasses.replace(definition, trials=1)
        tune(warm, tempfile.mkdtemp(), executor="serial", progress=False, figures=False)
        for executor, workers in (("serial", 1), ("processes", args.workers)):
            walls, cpus = [], []
            for _ in range(args.repeats):
                out = tempfile.mkdtemp(prefix=f"bench-tune-{executor}-")
                cpu, start = _cpu(), time.perf_counter()
                tune(
                    definition,
                    out,
                    executor=executor,
                    workers=workers,
                    progress=False,
                    figures=False,
                )
                walls.append(time.perf_counter() - start)
                cpus.append(_cpu() - cpu)
            wall, cpu = statistics.median(walls), statistics.median(cpus)
            print(
                f"{controller:7s} {executor:10s} ({workers} workers) {args.trials} trials × "
                f"{args.cases} cases: wall {wall:6.2f} s, CPU {cpu:6.2f} s, "
                f"{args.trials / wall:6.2f} trials/s, {args.trials * args.cases / wall:6.1f} "
                "cases/s (medians of %d)" % args.repeats
            )


if __name__ == "__main__":
    main()
