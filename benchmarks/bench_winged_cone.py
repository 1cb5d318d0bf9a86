"""Benchmark: what the winged cone costs against the paper's plant, per step and per piece.

    python benchmarks/bench_winged_cone.py [--pairs 5]

All measured in this run, CPU time (``time.process_time``), medians over interleaved pairs
(the machines are shared and noisy); the loops are compiled (and cached) before timing:

1. per Euler step, 30 s of the §5 case at dt = 1e-3 s, TSM cascade, every signal recorded:
   the paper's plant (baseline) against the winged cone flown by its moments and by its
   surfaces (allocation, servos, effectiveness), run one after the other in each sample, and
   the ratio surfaces / moments of each sample;
2. the pieces: one control allocation (feasible command, infeasible command), one evaluation
   of the winged cone's right-hand side against the paper plant's;
3. one box-constrained least squares (``effectors.box_least_squares``), over problems built as
   the allocation's first Gauss-Newton step builds them (random α, surface positions and
   commands, half of the commands beyond what the surfaces give), called from compiled code;
   and how many of them the active-set path certifies (the rest fall back to the 27-face
   enumeration).
"""

import argparse
import statistics
import time

import numpy as np
from numba import njit

import nsvctl
from nsvctl import CascadeOptions, WingedCone
from nsvctl.vehicles.effectors import (
    allocate,
    box_least_squares,
    produced_moments,
    _certified_face,
    _normal_equations,
)
from nsvctl.vehicles.protocol import vehicle_model
from nsvctl.studies.scenario import Scenario, winged_cone_scenario
from nsvctl.studies.study import simulate_cascade
from nsvctl.vehicles.winged_cone_aero import surface_increments, surface_moment_slopes

STEPS = 30000


def cpu(f, repeat=3):
    """Best of ``repeat`` CPU times of ``f()`` (s)."""
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        f()
        best = min(best, time.process_time() - start)
    return best


def per_step_runs(pairs):
    runs = {
        "paper plant, moments": (Scenario(T=30.0), CascadeOptions()),
        "winged cone, moments": (
            winged_cone_scenario(T=30.0),
            CascadeOptions(moment_upper=5e6, moment_lower=-5e6),
        ),
        "winged cone, surfaces": (
            winged_cone_scenario(T=30.0),
            vehicle_model("winged-cone").options,
        ),
    }
    for scenario, options in runs.values():
        simulate_cascade(scenario, "tuned", options)  # compile or load
    samples = {name: [] for name in runs}
    for _ in range(pairs):  # interleaved
        for name, (scenario, options) in runs.items():
            samples[name].append(
                cpu(lambda: simulate_cascade(scenario, "tuned", options)) / STEPS * 1e6
            )
    base = statistics.median(samples["paper plant, moments"])
    print(
        "== per Euler step, 30 s §5 case, dt = 1e-3 s, TSM cascade, all signals recorded "
        "(CPU us/step, medians) =="
    )
    for name, values in samples.items():
        m = statistics.median(values)
        print(
            f"{name:24s} {m:7.3f} us/step   ratio to the paper plant {m / base:5.2f}   "
            f"(samples {[round(v, 3) for v in values]})"
        )
    ratios = [
        s / m for s, m in zip(samples["winged cone, surfaces"], samples["winged cone, moments"])
    ]
    print(
        f"winged cone, surfaces / moments, per sample: median {statistics.median(ratios):5.2f}"
        f"   (samples {[round(r, 2) for r in ratios]})"
    )


def pieces(pairs):
    wc = WingedCone()
    geometry = np.array([wc.S, wc.b, wc.cbar])
    scale = np.array([1.5e6, 5e6, 2e6])
    lower, upper = wc.actuators.position_limits
    alpha, work, out = np.radians(5.0), np.zeros(90), np.empty(3)
    mach, qbar = wc.mach, wc.dynamic_pressure
    feasible = produced_moments(
        np.radians([8.0, 4.0, -3.0]), alpha, mach, qbar, geometry, np.empty(3), np.empty(6)
    )
    infeasible = np.array([3e6, -8e6, 4e6])
    weights = np.ones(3)
    n = 20000

    def loop_allocate(command, start):
        for _ in range(n):
            allocate(
                command, start, alpha, mach, qbar, geometry, weights, scale, lower, upper, out, work
            )

    near = np.radians([7.9, 4.1, -3.0])
    plant, paper = nsvctl.winged_cone_plant(wc), nsvctl.nsv_plant()
    x = np.radians([5.0, 1.0, 2.0, 1.0, 0.5, -0.3])
    u_wc, u_paper, dx = np.zeros(12), np.zeros(9), np.empty(6)
    p_wc, p_paper = plant.param_vector(), paper.param_vector()
    w_wc, w_paper = np.zeros(plant.work), np.zeros(paper.work)

    def loop_rhs(update, u, p, w):
        for _ in range(n):
            update(0.0, x, u, p, w, dx)

    cases = {
        "allocation, feasible, servos near": lambda: loop_allocate(feasible, near),
        "allocation, feasible, servos at 0": lambda: loop_allocate(feasible, np.zeros(3)),
        "allocation, infeasible": lambda: loop_allocate(infeasible, np.zeros(3)),
        "winged-cone plant rhs": lambda: loop_rhs(plant.compiled_update, u_wc, p_wc, w_wc),
        "paper plant rhs": lambda: loop_rhs(paper.compiled_update, u_paper, p_paper, w_paper),
    }
    for f in cases.values():
        f()  # compile
    samples = {name: [] for name in cases}
    for _ in range(pairs):
        for name, f in cases.items():
            samples[name].append(cpu(f) / n * 1e9)
    print(
        "\n== pieces (CPU ns per call, medians; called from Python through a compiled "
        "dispatcher, so each includes ~100-200 ns of call overhead) =="
    )
    for name, values in samples.items():
        print(f"{name:36s} {statistics.median(values):9.0f} ns")


def box_problems(count):
    """``count`` box problems (A, r, x0, lower, upper stacked) as the allocation's first
    Gauss-Newton step builds them (in degrees, errors relative to the command limits)."""
    wc = WingedCone()
    qS, arms = wc.dynamic_pressure * wc.S, np.array([wc.b, wc.cbar, wc.b])
    scale = np.array([1.5e6, 5e6, 2e6])
    lower, upper = np.degrees(wc.actuators.position_limits)
    rng = np.random.default_rng(5)
    A, r = np.empty((count, 3, 3)), np.empty((count, 3))
    x0 = rng.uniform(lower, upper, (count, 3))
    slopes, increments = np.empty((3, 3)), np.empty(6)
    for n in range(count):
        alpha = rng.uniform(1.0, 11.0)
        command = rng.normal(size=3) * np.array([4e6, 1e7, 5e6]) * rng.choice([0.2, 1.0])
        W = qS * arms / scale
        surface_moment_slopes(wc.mach, alpha, *x0[n], slopes)
        surface_increments(wc.mach, alpha, *x0[n], increments)
        A[n] = W[:, None] * slopes
        r[n] = W * (increments[3:] - command / (qS * arms))
    return A, r, x0, np.tile(lower, (count, 1)), np.tile(upper, (count, 1))


@njit
def _solve_all(A, r, x0, lower, upper, out, work):
    total = 0.0
    for n in range(A.shape[0]):
        total += box_least_squares(A[n], r[n], x0[n], lower[n], upper[n], out, work)
    return total


def box_least_squares_cost(pairs):
    problems, out, work = box_problems(20000), np.empty(3), np.zeros(36)
    _solve_all(*problems, out, work)  # compile
    samples = [cpu(lambda: _solve_all(*problems, out, work)) / 20000 * 1e9 for _ in range(pairs)]
    certified = 0
    for n in range(20000):
        _normal_equations(problems[0][n], problems[1][n], work)
        certified += _certified_face(*(p[n] for p in problems), out, work) >= 0.0
    print(
        f"\n== box least squares, 20000 problems of the allocation's first step ==\n"
        f"{statistics.median(samples):9.0f} ns per call (median of {pairs}, samples "
        f"{[round(v) for v in samples]}); certified by the active-set path: {certified}, "
        f"the enumeration for the other {20000 - certified}"
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=5)
    args = parser.parse_args()
    per_step_runs(args.pairs)
    pieces(args.pairs)
    box_least_squares_cost(args.pairs)


if __name__ == "__main__":
    main()
