"""The hand-written §5 cascade of the per-step benchmark (benchmarks/hand_cascade.py) is the
loop nsvctl runs: same signals as the fused tier, same metrics as the one-case batch.

These tests check wiring, not correctness: the hand loop calls nsvctl's own kernels, plant
functions and metric accumulator, so a wrong equation or metric in those is in both sides
and passes here.  The equations and metrics themselves are checked against independent
derivations in tests/test_independent.py."""

import pathlib
import sys

import numpy as np
import pytest

from nsvctl.engine.batch import simulate_batch
from nsvctl.studies.scenario_batch import scenario_batch
from nsvctl.studies.scenario import Scenario, Sinusoids
from nsvctl.studies.study import simulate_cascade

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))
from hand_cascade import AGREEMENT, NRECORDED, run_hand_cascade  # noqa: E402

SCENARIOS = {
    "paper §5": Scenario(T=6.0),
    # other numbers everywhere the hand loop reads them: uncertainty, inertia, disturbance
    # scale, initial state (off the command), commands
    "perturbed": Scenario(
        T=6.0,
        eps_F=-0.2,
        eps_M=0.3,
        inertia_scale=1.2,
        disturbance_scale=2.0,
        initial_state_deg=(4.0, -1.0, 3.0, 2.0, -3.0, 1.0),
        command=Sinusoids(
            offset=(1.0, 1.0, 4.0),
            amplitude=((3.0,), (0.5,), (1.0,)),
            frequency=((0.7,), (0.3,), (0.4,)),
        ),
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_hand_loop_records_the_fused_tiers_signals(name):
    scenario = SCENARIOS[name]
    fused = simulate_cascade(scenario, engine="fused")
    reference = np.vstack([fused.outputs, fused.states])
    hand, _ = run_hand_cascade(scenario)
    assert hand.shape == reference.shape == (NRECORDED, scenario.timepts.size)
    size = np.max(np.abs(reference), axis=1)
    assert np.all(np.ptp(np.asarray(fused.states)[:6], axis=1) > 0)  # the vehicle moves
    difference = np.max(np.abs(hand - reference), axis=1) / np.where(size > 0, size, 1.0)
    worst = int(np.argmax(difference))
    labels = list(fused.output_labels) + list(fused.state_labels)
    assert difference[worst] <= AGREEMENT, (labels[worst], difference[worst])


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENARIOS)
def test_hand_loop_accumulates_the_batchs_metrics(name):
    scenario = SCENARIOS[name]
    batch = simulate_batch(scenario_batch([scenario]), metrics_only=True, threads=1)
    records, hand = run_hand_cascade(scenario, record=False, metrics=True)
    assert records.shape[1] == 0
    assert hand.keys() == batch.metrics.keys()
    assert hand.pop("finite") and bool(batch.metrics["finite"][0])
    for key, value in hand.items():
        assert value == pytest.approx(float(batch.metrics[key][0]), rel=AGREEMENT, abs=0.0), key
