"""Batches of §5 scenarios: one system object per structure, and each case's own system."""

import numpy as np
import pytest

import nsvctl
from nsvctl.blocks.params import CascadeOptions
from nsvctl.engine.batch import CaseBatch, simulate_batch
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.scenario_batch import scenario_batch

T, DT = 0.3, 1e-3


def _later_batch():
    """A batch made after another of the same structure (so sharing its system object),
    with numbers of its own: other uncertainties, gains, boundary layer and initial state."""
    first = scenario_batch([Scenario(T=T, dt=DT, eps_F=0.3, eps_M=-0.3)])
    cases = [
        Scenario(T=T, dt=DT, eps_F=-0.2, eps_M=0.1, initial_state_deg=(4.0, 1.0, -2.0, 0, 0, 0)),
        Scenario(T=T, dt=DT, eps_F=0.1, eps_M=0.25, disturbance_scale=1.5),
    ]
    later = scenario_batch(cases, ["paper", "tuned"], [CascadeOptions(phi=0.03), CascadeOptions()])
    return first, later


def test_a_later_batch_of_one_structure_shares_the_first_batchs_system_object():
    first, later = _later_batch()
    assert later.system is first.system  # what makes the check below necessary


def test_each_case_of_a_shared_system_simulates_alone_as_the_batch_runs_it():
    """The shared system's defaults are no case's in particular: ``case_system(c)`` is case
    c's own loop, and ``case_params(c)`` its named parameters; either simulated alone gives
    the batch's run of that case to the last bit."""
    _, later = _later_batch()
    t = nsvctl.time_grid(T, DT)
    result = simulate_batch(later, metrics=False, threads=1)
    for c in range(len(later)):
        own = nsvctl.simulate(
            later.case_system(c), t, initial_state=later.initial_state[c], engine="fused"
        )
        np.testing.assert_array_equal(own.outputs, result.records[c], err_msg=f"case {c}")
        named = nsvctl.simulate(
            later.system,
            t,
            initial_state=later.initial_state[c],
            params=later.case_params(c),
            engine="fused",
        )
        np.testing.assert_array_equal(named.outputs, result.records[c], err_msg=f"case {c}")
    alone = nsvctl.simulate(later.system, t, initial_state=later.initial_state[1], engine="fused")
    assert not np.array_equal(alone.outputs, result.records[1])  # the hazard itself


def test_a_case_index_out_of_range_is_refused_naming_it():
    _, later = _later_batch()
    for method in (later.case_system, later.case_params):
        with pytest.raises(ValueError, match=r"case=2: must be an integer in \[0, 2\)"):
            method(2)


def test_a_batch_of_ones_own_system_gives_its_cases_by_their_parameters():
    """A batch made from a user's own system: case c is that system run with its named
    parameters; the batch builds no other system for it."""
    import control

    lag = nsvctl.linear_block(control.tf([1.0], [1.0, 1.0], inputs="u", outputs="y", name="lag"))
    loop = control.interconnect([lag], inputs="u", outputs="y")
    t = nsvctl.time_grid(0.5, 1e-3)
    batch = CaseBatch.from_system(loop, t, 1.0, params={"lag.B": [[[1.0]], [[2.0]]]})
    for c, response in enumerate(batch.responses()):
        alone = nsvctl.simulate(batch.system, t, 1.0, params=batch.case_params(c), engine="fused")
        np.testing.assert_array_equal(alone.outputs, response.outputs)
        assert batch.case_params(c)["lag.B"][0, 0] == c + 1.0
    with pytest.raises(ValueError, match=r"case_system: .*params=batch.case_params\(c\)"):
        batch.case_system(0)
