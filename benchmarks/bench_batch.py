"""Benchmark: repeated batches of one loop, as a tuning makes them, against the compiled run.

Run from a checkout::

    python benchmarks/bench_batch.py [--pairs 7] [--cases 8]

What it prints, measured in this one run (CPU time, ``time.process_time``, medians
over interleaved pairs):

1. the §5 scenario cascade, one 30 s case: ``simulate_batch(batch, metrics_only=True)``
   called again and again on one ``CaseBatch`` (what each generation of a tuning does)
   against the compiled run alone (``run_batch`` with the same arrays), and the cost of
   a call besides its steps (a call of an 11-point batch of the same structure), each as
   a fraction of the run;
   then the paper campaign's case construction: ``scenario_batch`` of 25 of its
   scenarios, per case (target <= 1 ms), against a case's compiled run;
2. a sweep of the README's §3 loop (``--cases`` values of the observer gain K, 10 s at
   dt = 1e-3 s): ``nsvctl.simulate_batch(loop, t, U, X0, params=[...])`` against the
   compiled runs of its cases alone, and against ``nsvctl.simulate`` case by case;
3. ``nsvctl.simulate(engine="auto")`` called again and again on one winged-cone scenario
   loop (2 s) against its compiled run alone.
"""

import argparse
import os
import statistics
import time

import control
import numba
import numpy as np

import nsvctl
from nsvctl.engine.batch import CaseBatch, simulate_batch
from nsvctl.engine.integrate import Recording, run, run_batch
from nsvctl.studies.metrics import (
    TRACKING_SIGNALS,
    OBSERVER_SIGNALS,
    metric_settings,
    new_accumulators,
)
from nsvctl.studies.scenario import Scenario, winged_cone_scenario
from nsvctl.studies.scenario_batch import scenario_batch
from nsvctl.studies.study import scenario_system, cascade_initial_state
from nsvctl.engine import codegen


@numba.njit
def F(x, out):
    out[0] = -np.sin(x[0])


@numba.njit
def G(x, out):
    out[0, 0] = 2.0 + np.cos(x[0])


def cpu(f):
    start = time.process_time()
    f()
    return time.process_time() - start


def pairs(a, b, n):
    """Medians of ``n`` interleaved CPU timings of ``a`` and ``b`` (one warm-up each)."""
    a(), b()
    ta, tb = [], []
    for _ in range(n):
        ta.append(cpu(a))
        tb.append(cpu(b))
    return statistics.median(ta), statistics.median(tb)


def cascade(n):
    batch = scenario_batch([Scenario(T=30.0)])
    loop, system = batch.loop, batch.system
    labels = list(system.output_labels) + list(system.state_labels)
    indices = np.array([labels.index(s) for s in TRACKING_SIGNALS + OBSERVER_SIGNALS])
    settings = np.array([metric_settings(m, 5.0) for m in batch.moment_limits])
    t = nsvctl.time_grid(batch.T, batch.dt)

    def call():
        simulate_batch(batch, metrics_only=True, threads=1)

    def compiled():
        run_batch(
            loop,
            t,
            batch.initial_state.copy(),
            batch.params,
            batch.method,
            Recording(1, ()),
            observe=(indices, settings, new_accumulators(1)),
        )

    whole, alone = pairs(call, compiled, n)
    short = scenario_batch([Scenario(T=0.01)])  # the same structure, 11 points
    short_call = lambda: simulate_batch(short, metrics_only=True, threads=1, t_skip=0.0)  # noqa
    short_call()
    fixed = statistics.median(cpu(lambda: [short_call() for _ in range(50)]) / 50 for _ in range(n))
    print(
        f"§5 cascade, 30 s, one case ({loop.tier} tier): simulate_batch {whole * 1e3:.1f} ms "
        f"per call, the compiled run {alone * 1e3:.1f} ms: difference "
        f"{(whole - alone) / alone * 100:.2f} % of the run (target <= 1 %); the cost of a "
        f"call besides its steps (a batch of 11 points) {fixed * 1e3:.2f} ms, "
        f"{fixed / alone * 100:.2f} % of the run (target <= 1 %)"
    )


def construction(n, cases=25):
    """The paper campaign's case construction: ``scenario_batch`` of ``cases`` scenarios of
    its kind (ε_F, ε_M drawn in ±30 %, φ = 0.01), per case, against the compiled run of a
    case (batches of one structure share one system object, as a campaign's do)."""
    rng = np.random.default_rng(1)
    options = nsvctl.CascadeOptions(phi=0.01)
    scenarios = [Scenario(T=30.0, eps_F=a, eps_M=b) for a, b in rng.uniform(-0.3, 0.3, (cases, 2))]
    batch = scenario_batch(scenarios, "tuned", options)
    build, run_one = pairs(
        lambda: scenario_batch(scenarios, "tuned", options),
        lambda: simulate_batch(batch, metrics_only=True, threads=1),
        n,
    )
    per_case = build / cases
    print(
        f"paper campaign, case construction (scenario_batch of {cases}): {per_case * 1e3:.2f} "
        f"ms per case (target <= 1 ms), {per_case / (run_one / cases) * 100:.1f} % of a "
        f"case's compiled run ({run_one / cases * 1e3:.1f} ms)"
    )


def readme_sweep(n, cases):
    gains = nsvctl.LoopGains.from_values(
        K=20, Lambda=1.0, Gamma=0.5, M=10, W=0.5, theta=0.5, B=3, L=0.5
    )
    limits = nsvctl.SaturationLimits(upper=1.5, lower=-1.0)
    blocks = [
        nsvctl.affine_plant(1, F, G),
        nsvctl.saturation(1, limits, inputs="v", outputs="u"),
        nsvctl.tsm_observer(1, F, G, gains.observer),
        nsvctl.auxiliary_system(1, G, gains.auxiliary, limits=limits),
        nsvctl.tsm_law(1, F, G, gains.law),
    ]
    loop = control.interconnect(
        blocks,
        inplist=["yd[0]", "dyd[0]", "d[0]"],
        outlist=["x[0]", "u[0]", "Dhat[0]"],
        inputs=["yd", "dyd", "d"],
        outputs=["x", "u", "Dhat"],
    )
    t = nsvctl.time_grid(10.0, 1e-3)
    U = np.vstack([0.5 * np.sin(t), 0.5 * np.cos(t), 0.3 + 0.2 * np.sin(2 * t)])
    X0 = nsvctl.initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0})
    params = [{"tsm_observer.K": [k]} for k in np.linspace(10.0, 40.0, cases)]
    batch = CaseBatch.from_system(loop, t, U, X0, params)
    compiled_loop = batch.loop

    def sweep():
        nsvctl.simulate_batch(loop, t, U, X0, params=params)

    def compiled():
        for c in range(cases):
            run(compiled_loop, t, U, X0, "euler", batch.params[c], Recording())

    whole, alone = pairs(sweep, compiled, n)
    single, _ = pairs(
        lambda: [nsvctl.simulate(loop, t, U, X0, params=p) for p in params], lambda: None, n
    )
    print(
        f"README §3 loop, {cases} cases × 10 s ({compiled_loop.tier} tier): simulate_batch "
        f"{whole * 1e3:.1f} ms, the compiled runs {alone * 1e3:.1f} ms: overhead "
        f"{(whole - alone) / alone * 100:.2f} % of the runs; nsvctl.simulate case by case "
        f"{single * 1e3:.1f} ms ({single / whole:.2f}× the batch)"
    )


def winged_cone(n):
    scenario = winged_cone_scenario(T=2.0)
    system = scenario_system(scenario)
    t = nsvctl.time_grid(scenario.T, scenario.dt)
    x0 = cascade_initial_state(system, scenario.initial_state)
    nsvctl.simulate(system, t, 0.0, x0)
    loop = codegen.compile_system(system, tier=codegen.choose_tier(system, work=t.size))
    P, U = loop.param_vector(), np.zeros((0, t.size))
    whole, alone = pairs(
        lambda: nsvctl.simulate(system, t, 0.0, x0),
        lambda: run(loop, t, U, x0, "euler", P, Recording()),
        n,
    )
    print(
        f"winged cone, 2 s ({loop.tier} tier): nsvctl.simulate(engine='auto') "
        f"{whole * 1e3:.1f} ms per call, the compiled run {alone * 1e3:.1f} ms: overhead "
        f"{(whole - alone) * 1e3:.2f} ms, {(whole - alone) / alone * 100:.1f} % of the run"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=7)
    parser.add_argument("--cases", type=int, default=8)
    args = parser.parse_args()
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}")
    cascade(args.pairs)
    construction(args.pairs)
    readme_sweep(args.pairs, args.cases)
    winged_cone(args.pairs)
    print(f"load at the end: {os.getloadavg()[0]:.2f}")
