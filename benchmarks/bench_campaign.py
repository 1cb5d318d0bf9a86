"""Campaign throughput: serial, local processes and Dask on the same cases.

Runs the same campaign (the §5 scenario at dt = 1e-3 s, ε_F, ε_M ∈ [-30 %, +30 %])
with each executor on this machine and prints, against the targets of issue 30: cases per
second (wall time, and CPU time of this process and its workers, ``time.process_time`` and
``RUSAGE_CHILDREN``), the efficiency of the process executor (its rate over the workers
times the serial rate, both measured in this run), and the case construction
(``scenario_batch`` of one batch of the campaign's cases, ms per case).  The compiled code is
warmed first as a user who ran the campaign before has it: one case evaluated as the
campaign evaluates it, which declares the campaign's work and so compiles the fused loop.

With ``--breakdown``, it first says where a serial case's CPU time goes, measured in
interleaved rounds (medians): the campaign's task (``evaluate_batch``), the compiled batch
it runs with the metrics accumulated and without them (the per-step hook's share), and the
Python around it (sampling and configuring the cases).

    python benchmarks/bench_campaign.py [--cases 1000] [--workers 2] [--executors serial processes]
        [--breakdown]
"""

import argparse
import dataclasses
import os
import resource
import statistics
import tempfile
import time

from nsvctl.analysis.campaign import (
    _tsm_metrics,
    case_parameters,
    configure_case,
    evaluate_batch,
    load_campaign,
)
from nsvctl.analysis.executors import run_campaign
from nsvctl.analysis.campaign_report import summarize, format_summary
from nsvctl.studies.scenario_batch import scenario_batch
from nsvctl.engine.batch import simulate_batch

HERE = os.path.dirname(os.path.abspath(__file__))
SERIAL_TARGET, EFFICIENCY_TARGET, CONSTRUCTION_TARGET = 25.0, 0.85, 1.0


def cpu_now():
    """CPU seconds of this process and of its finished children."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def construction(campaign, repeats=7):
    """Median CPU ms per case of ``scenario_batch`` of the campaign's batches of cases."""
    size = campaign.batch_size
    configured = [  # the campaign's cases again if it has fewer
        configure_case(campaign, case_parameters(campaign, i % campaign.cases)[0])
        for i in range(size * (repeats + 1))
    ]
    times = []
    for k in range(repeats + 1):
        chunk = configured[k * size : (k + 1) * size]
        start = time.process_time()
        scenario_batch(*([c[j] for c in chunk] for j in (0, 2, 1)))
        times.append((time.process_time() - start) / size * 1e3)
    return statistics.median(times[1:])  # the first builds the structure's parts


def breakdown(campaign, cases=5, rounds=9):
    """Median CPU ms per case of what a serial case runs, part by part, in interleaved rounds."""
    indices = list(range(cases))
    configured = [configure_case(campaign, case_parameters(campaign, i)[0]) for i in indices]
    work = campaign.cases * int(round(configured[0][0].T / configured[0][0].dt) + 1)

    def without_hook():  # the campaign's batch call (_tsm_metrics) with the hook off
        batch = scenario_batch(*([c[j] for c in configured] for j in (0, 2, 1)))
        simulate_batch(batch, metrics=False, signals=(), threads=1, expected_work=work)

    parts = {
        "the campaign's task (evaluate_batch)": lambda: evaluate_batch(campaign, indices),
        "scenario_batch + compiled run, metrics": lambda: _tsm_metrics(campaign, configured),
        "scenario_batch + compiled run, no hook": without_hook,
        "sampling and configuring the cases": lambda: [
            configure_case(campaign, case_parameters(campaign, i)[0]) for i in indices
        ],
    }
    for part in parts.values():
        part()  # compiles the run without the hook's accumulators
    times = {name: [] for name in parts}
    for _ in range(rounds):
        for name, part in parts.items():
            start = time.process_time()
            part()
            times[name].append((time.process_time() - start) / cases * 1e3)
    steps = work / campaign.cases
    for name, values in times.items():
        ms = statistics.median(values)
        print(f"  {name:42s} {ms:7.2f} ms per case ({ms / steps * 1e3:.3f} µs per step)")
    print(f"  ({cases} cases per call, {rounds} rounds, load {os.getloadavg()[0]:.2f})")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--executors", nargs="+", default=["serial", "processes", "dask"])
    parser.add_argument("--breakdown", action="store_true", help="where a case's time goes")
    args = parser.parse_args()
    base = load_campaign(os.path.join(HERE, "..", "examples", "campaign_paper_eps30.toml"))
    campaign = dataclasses.replace(base, cases=args.cases)
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    evaluate_batch(campaign, [0])  # warm: the compiled code a user's second run finds
    if args.breakdown:
        print("where a serial case's CPU time goes:")
        breakdown(campaign)
    per_case = construction(campaign)
    print(
        f"case construction (scenario_batch of {campaign.batch_size}): {per_case:.3f} ms per "
        f"case (target <= {CONSTRUCTION_TARGET:g} ms)"
    )
    rates, cpu_rates, rows = {}, {}, None
    for executor in args.executors:
        out = tempfile.mkdtemp(prefix=f"bench-{executor}-")
        workers = 1 if executor == "serial" else args.workers
        start, cpu_start = time.perf_counter(), cpu_now()
        rows = run_campaign(campaign, out, executor=executor, workers=workers, progress=False)
        wall, cpu = time.perf_counter() - start, cpu_now() - cpu_start
        rates[executor] = args.cases / wall
        cpu_rates[executor] = args.cases / cpu  # per core
        print(
            f"{executor:10s} {args.cases} cases in {wall:7.1f} s wall: {rates[executor]:6.2f} "
            f"cases/s; {cpu:7.1f} s CPU: {cpu_rates[executor]:6.2f} cases per CPU second "
            f"({workers} workers, load {os.getloadavg()[0]:.2f})"
        )
    if "serial" in rates:
        print(
            f"serial: {rates['serial']:.2f} cases/s wall, {cpu_rates['serial']:.2f} per CPU "
            f"second (target >= {SERIAL_TARGET:g} cases/s)"
        )
    if "serial" in rates and "processes" in rates:
        print(
            f"efficiency of {args.workers} processes: wall "
            f"{rates['processes'] / (args.workers * rates['serial']):.2f}, "
            f"CPU {cpu_rates['processes'] / cpu_rates['serial']:.2f} "
            f"(target >= {EFFICIENCY_TARGET:g}; CPU: the serial CPU per case over the processes')"
        )
    if "processes" in rates:
        for executor, rate in rates.items():
            print(f"{executor:10s} / processes = {rate / rates['processes']:.2f}")
    print(f"load at the end: {os.getloadavg()[0]:.2f}")
    print()
    print(format_summary(summarize(campaign, rows)))


if __name__ == "__main__":
    main()
