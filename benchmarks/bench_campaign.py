"""Campaign throughput: serial, local processes and Dask on the same cases.

Runs the same campaign (the §5 scenario at dt = 1e-3 s, ε_F, ε_M ∈ [-30 %, +30 %])
with each executor on this machine and prints cases per second and the ratios
against the local process executor measured in the same run.

    python benchmarks/bench_campaign.py [--cases 1000] [--workers 2]
"""

import argparse
import dataclasses
import os
import tempfile
import time

from nsvctl.analysis.campaign import load_campaign
from nsvctl.analysis.executors import run_campaign
from nsvctl.analysis.campaign_report import summarize, format_summary

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--executors", nargs="+", default=["serial", "processes", "dask"])
    args = parser.parse_args()
    base = load_campaign(os.path.join(HERE, "..", "examples", "campaign_paper_eps30.toml"))
    campaign = dataclasses.replace(base, cases=args.cases)
    # warm the compiled-code cache so that no executor pays the first compilation
    run_campaign(
        dataclasses.replace(campaign, cases=1, name="warm"),
        tempfile.mkdtemp(),
        executor="serial",
        progress=False,
    )
    rates, rows = {}, None
    for executor in args.executors:
        out = tempfile.mkdtemp(prefix=f"bench-{executor}-")
        start = time.perf_counter()
        rows = run_campaign(campaign, out, executor=executor, workers=args.workers, progress=False)
        wall = time.perf_counter() - start
        rates[executor] = args.cases / wall
        print(
            f"{executor:10s} {args.cases} cases in {wall:7.1f} s: {rates[executor]:6.2f} cases/s"
            f" ({args.workers if executor != 'serial' else 1} workers)"
        )
    if "processes" in rates:
        for executor, rate in rates.items():
            print(f"{executor:10s} / processes = {rate / rates['processes']:.2f}")
    print()
    print(format_summary(summarize(campaign, rows)))


if __name__ == "__main__":
    main()
