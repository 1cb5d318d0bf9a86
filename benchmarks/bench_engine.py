"""Benchmark: the compiled engine against the python-control block path, on the §5 scenario.

Run from the repository root (takes a few minutes, most of it the cold compilation)::

    python benchmarks/bench_engine.py            # or --skip-cold to reuse the cache

What it prints, all measured in this one run on this machine:

1. compilation: a fresh numba cache (``NUMBA_CACHE_DIR`` = a new temporary
   directory, in a subprocess) and then a second subprocess on that cache;
2. the block path per step: ``nsvctl.simulate.simulate`` (Euler, RK4),
   ``control.input_output_response`` with ``FixedStepRK4``, and with its
   default RK45 (boundary layer; and exact sign, in a subprocess under a
   timeout).  Short horizons; the per-step cost is extrapolated to 30 s;
3. the fast engine: full 30 s runs, first on the block path's own input array
   (``simulate_nsv_cascade``, the same call as ``nsvctl.simulate``) with the
   ratios per step against the fixed-step block path measured here, then on
   the scenario (``simulate_cascade``, inputs made in the compiled loop) at
   dt = 1e-3 s and 1e-4 s;
4. batch throughput on 1 and 2 threads;
5. what one evaluation of the cascade's right-hand side costs, and its
   largest parts (kernels called in compiled loops at a state of the run).

Wall time is what a user waits; CPU time (``time.process_time``) is printed for
the single-threaded runs too, because the machines this runs on are shared.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np
import control

from nsvctl.params import CascadeOptions, GAIN_SETS
from nsvctl.loops import nsv_cascade
from nsvctl.scenario import Scenario, scenario_inputs
from nsvctl.simulate import simulate, FixedStepRK4
from nsvctl.study import cascade_initial_state, simulate_cascade
from nsvctl import kernels
from nsvctl.plant import plant_derivative, fast_drift, fast_gain
from nsvctl.engine import (CaseBatch, simulate_batch, simulate_nsv_cascade, _cascade_params,
                           _cascade_rhs, _tsm_controller, _unowned, _CASCADE_WORK_ROWS)

COMPILE_PROBE = """
import json, time
t0 = time.perf_counter()
import numpy as np, numba
from nsvctl import LoopGains, SaturationLimits
from nsvctl import engine
from nsvctl.scenario import Scenario
from nsvctl.study import simulate_cascade
t1 = time.perf_counter()
simulate_cascade(Scenario(T=0.01))                      # scenario runs, 1-thread batches
t2 = time.perf_counter()
engine.simulate_batch(engine.CaseBatch.from_scenarios([Scenario(T=0.01)] * 2), t_skip=0.0,
                      threads=2)                        # parallel batches
t3 = time.perf_counter()
engine.simulate_nsv_cascade(np.arange(11) * 1e-3)       # runs on input arrays
t4 = time.perf_counter()
F = numba.njit(lambda x: -x)
G = numba.njit(lambda x: np.eye(2))
engine.simulate_tsm_loop(F, G, 2, LoopGains(), SaturationLimits(1.0, -1.0), np.arange(11) * 1e-3)
t5 = time.perf_counter()
compiled = (engine._cascade_cases, engine._cascade_cases_parallel, engine._integrate)
print(json.dumps({"import": t1 - t0, "scenario": t2 - t1, "parallel": t3 - t2, "array": t4 - t3,
                  "generic": t5 - t4,
                  "hits": [sum(f.stats.cache_hits.values()) for f in compiled],
                  "misses": [sum(f.stats.cache_misses.values()) for f in compiled]}))
"""

RK45_PROBE = """
import sys, time, json, control
from nsvctl.params import CascadeOptions, GAIN_SETS
from nsvctl.loops import nsv_cascade
from nsvctl.scenario import Scenario, scenario_inputs
from nsvctl.study import cascade_initial_state
sc = Scenario(T=float(sys.argv[1]))
loop = nsv_cascade("tuned", CascadeOptions(phi=float(sys.argv[2])), sc.vehicle)
t = sc.timepts
start = time.perf_counter()
control.input_output_response(loop, t, scenario_inputs(sc, t),
                              cascade_initial_state(loop, sc.initial_state))
print(json.dumps({"wall": time.perf_counter() - start}))
"""


def line(text=""):
    print(text, flush=True)


def machine():
    model = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo")
                  if ln.startswith("model name")), "unknown CPU")
    return f"{model}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}"


def probe(code, env, args=(), timeout=None):
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                         text=True, env={**os.environ, "PYTHONWARNINGS": "ignore", **env},
                         timeout=timeout, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def compile_times():
    line("== compilation (subprocesses, fresh cache, then the same cache again) ==")
    with tempfile.TemporaryDirectory() as cache:
        for label in ("cold (empty cache)", "cached (2nd process)"):
            r = probe(COMPILE_PROBE, {"NUMBA_CACHE_DIR": cache})
            line(f"{label:21s} import {r['import']:5.1f} s | first call: scenario (1-thread "
                 f"batch) {r['scenario']:5.1f} s, parallel batch {r['parallel']:5.1f} s, input "
                 f"array {r['array']:5.1f} s, generic loop {r['generic']:5.1f} s | cache hits "
                 f"{r['hits']}, misses {r['misses']}")
    line("(the generic loop compiles once per process for each user F, G: never cached)")


def timed(run, repeats=1):
    """(wall, CPU) seconds of the fastest of ``repeats`` calls: the machine is shared."""
    best = (np.inf, np.inf)
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        run()
        best = min(best, (time.perf_counter() - wall, time.process_time() - cpu))
    return best


def block_path(dt=1e-3):
    """Per-step cost of the block path (µs/step, wall and CPU) on short horizons."""
    line(f"== block path, paper scenario, dt = {dt:g} s (short horizons, best of 3, per step) ==")
    costs = {}
    for method, T in (("euler", 0.5), ("rk4", 0.25)):
        sc = Scenario(T=T, dt=dt, method=method)
        loop = nsv_cascade("tuned", None, sc.vehicle)
        args = (loop, sc.timepts, scenario_inputs(sc),
                cascade_initial_state(loop, sc.initial_state))
        wall, cpu = timed(lambda: simulate(*args, method=method), repeats=3)
        n = sc.timepts.size - 1
        costs[method] = wall / n
        line(f"nsvctl.simulate ({method:5s})                 T = {T:4g} s: {wall:6.2f} s wall, "
             f"{wall / n * 1e6:8.0f} us/step wall, {cpu / n * 1e6:8.0f} us/step CPU")
    sc = Scenario(T=0.25, dt=dt)
    loop = nsv_cascade("tuned", None, sc.vehicle)
    t = sc.timepts
    wall, cpu = timed(lambda: control.input_output_response(
        loop, t, scenario_inputs(sc, t), cascade_initial_state(loop, sc.initial_state),
        solve_ivp_method=FixedStepRK4, solve_ivp_kwargs={"first_step": dt}), repeats=3)
    n = t.size - 1
    line(f"input_output_response + FixedStepRK4       T = 0.25 s: {wall:6.2f} s wall, "
         f"{wall / n * 1e6:8.0f} us/step wall, {cpu / n * 1e6:8.0f} us/step CPU")
    for phi, T, timeout in ((0.01, 2.0, 300), (0.0, 0.05, 120)):
        try:
            r = probe(RK45_PROBE, {}, (T, phi), timeout=timeout)
            line(f"input_output_response RK45, phi = {phi:4g}    T = {T:4g} s: {r['wall']:6.2f} s "
                 f"wall = {r['wall'] / T:7.2f} s per simulated s "
                 f"(~{r['wall'] / T * 30:7.0f} s for 30 s, extrapolated)")
        except subprocess.TimeoutExpired:
            line(f"input_output_response RK45, phi = {phi:4g}    T = {T:4g} s: "
                 f"not done after {timeout} s (killed)")
    return costs


def fast_engine(block_costs):
    """Full 30 s runs of the fast engine; ratios against the block path measured here."""
    loop = nsv_cascade("tuned")
    simulate_cascade(Scenario(T=0.01))                     # load the cached code
    line("== fast engine on the block path's inputs: simulate_nsv_cascade(t, U, x0), the same "
         "call as nsvctl.simulate (30 s, dt = 1e-3 s, best of 3) ==")
    per_step = {}
    for method in ("euler", "rk4"):
        sc = Scenario(T=30.0, method=method)
        args = (sc.timepts, scenario_inputs(sc), cascade_initial_state(loop, sc.initial_state))
        wall, cpu = timed(lambda: simulate_nsv_cascade(*args, vehicle=sc.vehicle, method=method),
                          repeats=3)
        n = sc.timepts.size - 1
        per_step[method] = wall / n
        line(f"{method:5s}: {wall * 1e3:7.1f} ms wall ({cpu * 1e3:7.1f} ms CPU), "
             f"{wall / n * 1e6:6.3f} us/step wall, {cpu / n * 1e6:6.3f} us/step CPU")
    line("== ratios per step: block path nsvctl.simulate / fast engine (same method, inputs, "
         "dt = 1e-3 s; whole calls) ==")
    for method in ("euler", "rk4"):
        fast = per_step[method]
        line(f"{method:5s}: block {block_costs[method] * 1e6:7.0f} us/step, fast {fast * 1e6:6.3f}"
             f" us/step: {block_costs[method] / fast:6.0f}x")
    line("== fast engine on the paper scenario: simulate_cascade(Scenario(T=30, dt, method)), "
         "inputs made in the compiled loop ==")
    for dt in (1e-3, 1e-4):
        for method in ("euler", "rk4"):
            sc = Scenario(T=30.0, dt=dt, method=method)
            n = sc.timepts.size - 1
            first = timed(lambda: simulate_cascade(sc))[0]
            wall, cpu = timed(lambda: simulate_cascade(sc), repeats=3 if dt == 1e-3 else 2)
            line(f"30 s, dt = {dt:g} s, {method:5s}: first call {first:6.3f} s, best "
                 f"{wall:6.3f} s wall ({cpu:6.3f} s CPU), {wall / n * 1e6:6.3f} us/step; "
                 f"block path (extrapolated) {block_costs[method] * n:7.0f} s")
    line("(a first call pays the first touch of its result memory: 0.2 GB at dt = 1e-4 s)")


def batch_throughput(n_cases=8):
    line(f"== batch: {n_cases} cases of the paper scenario, eps_F, eps_M in [-0.3, 0.3], "
         "30 s, dt = 1e-3 s, Euler ==")
    rng = np.random.default_rng(5)
    cases = [Scenario(eps_F=e, eps_M=m) for e, m in rng.uniform(-0.3, 0.3, (n_cases, 2))]
    batch = CaseBatch.from_scenarios(cases)
    simulate_batch(CaseBatch.from_scenarios(cases[:1]), metrics_only=True)   # load cached code
    for threads in (1, 2):
        result = simulate_batch(batch, metrics_only=True, threads=threads)
        line(f"metrics only, {threads} thread(s): {result.wall_time:6.2f} s, "
             f"{n_cases / result.wall_time:6.2f} runs/s, {result.bytes_per_case} bytes/case, "
             f"all finite: {bool(result.metrics['finite'].all())}")
    result = simulate_batch(batch, record_every=10, threads=2)
    line(f"all {len(result.signals)} signals every 10th step, 2 threads: "
         f"{result.wall_time:6.2f} s, {n_cases / result.wall_time:6.2f} runs/s, "
         f"{result.bytes_per_case / 2 ** 20:.1f} MiB/case")


def _looped(function):
    """A compiled loop calling ``function(*args)`` n times, on views without memory owner
    (as the engine's integrator passes them).  ``function`` must not be an inlined kernel
    (numba inlines no call with ``*args``): the parts below wrap them."""
    @numba.njit(error_model="numpy")
    def run(args, n):
        args = _unowned(args)
        total = 0.0
        for _ in range(n):
            total += function(*args)[0]
        return total
    return run


@numba.njit(error_model="numpy")
def _rhs_dx(x, u, params, dx, y, full, work):
    _cascade_rhs(x, u, params, dx, y, full, work)
    return dx


@numba.njit(error_model="numpy")
def _controller_v(x, c, yd, dyd, F, G, P, phi, tau_d, dc, y, work):
    return _tsm_controller(x, c, yd, dyd, F, G, None, False, P, phi, tau_d, dc, y, work)[0]


@numba.njit(error_model="numpy")
def _plant(x, moments, d_s, d_f, c, out, work):
    return plant_derivative(x, moments, d_s, d_f, c, out, work)


@numba.njit(error_model="numpy")
def _law(G, law_sum, out, work):
    return kernels.tsm_control(G, law_sum, out, work)


def evaluation_cost(n=200_000, repeats=5):
    line("== one evaluation of the cascade right-hand side and its parts, CPU ns per call "
         "(best of 5) ==")
    sc = Scenario(T=1.0)
    response = simulate_cascade(sc)                       # a state and input of a real run
    x, u = response.states[:, -1].copy(), response.inputs[:, -1].copy()
    params = _cascade_params(GAIN_SETS["tuned"], CascadeOptions(), sc.vehicle)
    vehicle, nominal, _, P, phi, tau_d = params[:6]
    omega = x[3:6].copy()
    first = list(response.state_labels).index("tsm_observer_f_z_f[0]")
    c = x[first:first + 9].copy()                         # rate-loop z, D̂, ξ
    F, G = fast_drift(omega, nominal), fast_gain(nominal)
    work = np.empty((_CASCADE_WORK_ROWS, 3))
    parts = {
        "_cascade_rhs, derivatives only": (_rhs_dx, (x, u, params, np.empty(x.size),
                                                     np.empty(60), False, work)),
        "_cascade_rhs, derivatives and outputs": (_rhs_dx, (x, u, params, np.empty(x.size),
                                                            np.empty(60), True, work)),
        "one TSM controller (rate loop)": (_controller_v, (omega, c, omega, omega, F, G, P, phi,
                                                           tau_d, np.empty(9), np.empty(15),
                                                           np.empty((12, 3)))),
        "plant_derivative (1)-(2)": (_plant, (x[:6].copy(), u[:3].copy(),
                                                        u[6:9].copy(), u[9:12].copy(), vehicle,
                                                        np.empty(6), np.empty((10, 3)))),
        "tsm_control (21), 3x3 solve": (_law, (G, omega, np.empty(3), np.empty((3, 3)))),
    }
    for name, (function, args) in parts.items():
        run = _looped(function)
        run(args, 1)
        best = np.inf
        for _ in range(repeats):
            start = time.process_time()
            run(args, n)
            best = min(best, time.process_time() - start)
        line(f"{name:40s} {best / n * 1e9:8.0f} ns")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-cold", action="store_true", help="skip the compilation probes")
    args = parser.parse_args()
    line(f"machine: {machine()}; numpy {np.__version__}, control {control.__version__}, "
         f"numba {numba.__version__}")
    if not args.skip_cold:
        compile_times()
    costs = block_path()
    fast_engine(costs)
    batch_throughput()
    evaluation_cost()
    line(f"load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
