"""Benchmark: what each value the §5 block functions compute again costs per Euler step.

    python benchmarks/hand_levers.py [--pairs 7]

The minimal hand loop of ``benchmarks/hand_cascade.py`` shares what the cascade's block
functions compute more than once per evaluation.  This benchmark adds each repeat back to it,
one at a time, and times the loop (30 s at dt = 1e-3 s, metrics only, as the one-case batch
runs): the difference to the hand loop is what sharing that value buys (or would buy the
compiled tiers).  The repeats (:data:`REPEATS`), as the block functions do them:

* ``resaturate``: the auxiliary systems' Δu = sat(v) - v from their own saturation of v
  (``auxiliary_update``) instead of the saturation block's output;
* ``G_f row norms``: the fast auxiliary system's ‖g_i‖ of G_f = J⁻¹ (and G_f) every step
  (``auxiliary_output``) instead of once per run;
* ``monitor's plant``: the disturbance monitor's second evaluation of the true plant (1)-(2)
  with its own trigonometry (``nsvctl.vehicles.nsv.disturbance_output``) instead of the
  plant's ẋ;
* ``trig per call``: the attitude trigonometry in each of the controller's F_s, G_s and the
  true plant (each a function of its own) instead of once per evaluation;
* ``all``: the four together.

Each variant is the hand loop's source with named substitutions (each must apply, so a change
of the hand loop fails here instead of timing something else), compiled in a temporary folder;
every variant must give the hand loop's metrics to the last bit (the repeats compute the same
values).  CPU time (``time.process_time``), best of 3 per sample, medians of interleaved
samples; the load average is printed (the machine is shared).
"""

import argparse
import importlib.util
import os
import pathlib
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

_SAT_RATE = (
    "deficit[i] = omega_c[i] - v_omega[i]",
    "deficit[i] = saturate(v_omega[i], rate_up[i], rate_lo[i]) - v_omega[i]",
)
_SAT_MOMENT = (
    "deficit[i] = moments[i] - v_M[i]",
    "deficit[i] = saturate(v_M[i], moment_up[i], moment_lo[i]) - v_M[i]",
)
_NORMS = (
    "        row_norms(G_s, gnorm_s)\n",
    "        row_norms(G_s, gnorm_s)\n        fast_gain(c, G_f)\n        row_norms(G_f, gnorm_f)\n",
)
_MONITOR = [
    (
        "    record = rec.shape[0] > 0\n",
        "    record = rec.shape[0] > 0\n"
        "    dplant2, plant_work2 = np.empty(6), np.empty((PLANT_WORK_ROWS, 3))\n",
    ),
    (
        "        matvec(G_s, omega, G_omega)\n",
        "        plant_derivative(plant, moments, d_s, d_f, true_c, dplant2, plant_work2)\n"
        "        matvec(G_s, omega, G_omega)\n",
    ),
    ("model_residual(dplant[i]", "model_residual(dplant2[i]"),
    ("model_residual(dplant[3 + i]", "model_residual(dplant2[3 + i]"),
]
_TRIG = [
    ("slow_drift(Omega, c, F_s, trig)", "slow_drift(Omega, c, F_s)"),
    ("slow_gain(Omega, G_s, trig)", "slow_gain(Omega, G_s)"),
    ("dplant, plant_work, trig)", "dplant, plant_work)"),
]
#: The repeats: name -> substitutions of the hand loop's source (old, new), each applied once
#: (both deficits of ``resaturate``, ...).
REPEATS = {
    "resaturate": [_SAT_RATE, _SAT_MOMENT],
    "G_f row norms": [_NORMS],
    "monitor's plant": _MONITOR,
    "trig per call": _TRIG,
    "all": [_SAT_RATE, _SAT_MOMENT, _NORMS] + _MONITOR + _TRIG,
}


def variant_source(substitutions):
    """The hand loop's source with ``substitutions`` applied, each exactly once.

    Parameters
    ----------
    substitutions : list of (str, str)
        (old, new) pairs of :data:`REPEATS`.

    Returns
    -------
    str
        The source, its loop compiled without numba's disk cache (each variant is a
        module of its own in a temporary folder).
    """
    source = (HERE / "hand_cascade.py").read_text()
    for old, new in [
        ('@njit(cache=True, error_model="numpy")', '@njit(error_model="numpy")')
    ] + list(substitutions):
        if source.count(old) != 1:
            raise AssertionError(f"{old!r} is not in benchmarks/hand_cascade.py exactly once")
        source = source.replace(old, new)
    return source


def load(source, folder):
    """Import ``source`` as a new module written in ``folder``.

    Parameters
    ----------
    source : str
    folder : str

    Returns
    -------
    types.ModuleType
    """
    path = pathlib.Path(folder) / f"hand_variant_{len(os.listdir(folder))}.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=7)
    args = parser.parse_args()
    from nsvctl.blocks.params import CascadeOptions
    from nsvctl.studies.metrics import metric_settings, new_accumulators
    from nsvctl.studies.scenario import Scenario

    scenario, options = Scenario(T=30.0), CascadeOptions()
    t = scenario.timepts
    dt = float(np.mean(np.diff(t)))

    def run(module):
        numbers = module.cascade_numbers(scenario, "tuned", options)
        x0, x = scenario.initial_state, np.zeros(module.NSTATES)
        x[0:6], x[6:9], x[18:21] = x0, x0[0:3], x0[3:6]
        acc = new_accumulators(1)[0]
        mp = (
            np.arange(len(module.METRIC_SIGNALS), dtype=np.int64),
            metric_settings(options.moment_limits, 5.0),
        )
        start = time.process_time()
        module.hand_cascade(t, dt, x, numbers, np.empty((0, module.NRECORDED)), acc, mp)
        return (time.process_time() - start) / t.size * 1e6, acc

    with tempfile.TemporaryDirectory() as folder:
        modules = {"hand loop": load(variant_source([]), folder)}
        modules.update({k: load(variant_source(s), folder) for k, s in REPEATS.items()})
        reference = run(modules["hand loop"])[1]
        for name, module in modules.items():
            if not np.array_equal(run(module)[1], reference):
                raise AssertionError(f"{name}: the metrics differ from the hand loop's")
        print(f"load before: {os.getloadavg()[0]:.2f}")
        samples = {name: [] for name in modules}
        for _ in range(args.pairs):
            for name, module in modules.items():
                samples[name].append(min(run(module)[0] for _ in range(3)))
    base = statistics.median(samples["hand loop"])
    print("== the hand loop with one repeat added back: CPU us/step, medians ==")
    for name, values in samples.items():
        median = statistics.median(values)
        print(f"{name:16s} {median:6.3f} us/step  {median - base:+6.3f}  ({median / base:.3f}x)")
    print(f"load after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
