"""Choices and defaults of the analyses that the command line shows, importing nothing.

So ``nsvctl --help`` lists them without loading the analyses
(:mod:`nsvctl.analysis.bounds`, :mod:`~nsvctl.analysis.executors`,
:mod:`~nsvctl.analysis.lqr`, :mod:`~nsvctl.analysis.compare` and
:mod:`~nsvctl.analysis.campaign` use or re-export them)."""

__all__ = ["SIGMA0_DEG", "EXECUTORS", "BASELINE_SETTINGS", "CONTROLLERS", "COMPARISON_SCENARIOS"]

#: Observer start offsets σ(0) = z(0) - x(0) of the Lemma-1 study
#: (:func:`nsvctl.analysis.bounds.simulate_observer_transient`): ±0.5° on the
#: attitude observer, ±2 °/s on the rate observer (alternating signs).
SIGMA0_DEG = (0.5, -0.5, 0.5, 2.0, -2.0, 2.0)

#: Where the cases of a campaign or a tuning run (:func:`nsvctl.analysis.executors.run_campaign`).
EXECUTORS = ("serial", "processes", "dask")

#: The LQR baselines of the comparison, tuned by :func:`nsvctl.analysis.lqr.tune_lqr` on the
#: §5 case (``docs/comparison.md``, "Tuning"): name -> the Bryson weights of
#: :class:`nsvctl.blocks.lqr_weights.BrysonWeights` and the other fields of
#: :class:`nsvctl.blocks.lqr_weights.LQRBaseline` (:data:`nsvctl.analysis.lqr.BASELINES` is
#: made of it).
BASELINE_SETTINGS = {
    "lqr": {"weights": {"attitude_deg": 0.1, "rate_deg": 20.0, "integral_time": 300.0}},
    "lqr_aw": {
        "weights": {"attitude_deg": 0.1, "rate_deg": 20.0, "integral_time": 0.1},
        "tracking_time": 0.03,
    },
}

#: The controllers of a comparison or a campaign: the TSM cascade and the LQR baselines.
CONTROLLERS = ("tsm",) + tuple(BASELINE_SETTINGS)

#: The scenarios of the comparison (:func:`nsvctl.analysis.compare.comparison_scenarios`):
#: name -> the changes to the §5 case of the vehicle (``paper``: none; ``nominal``: ε = 0, no
#: disturbance; ``eps_minus10``: ε_F = ε_M = -10 %; ``disturbance_x2``: both disturbances
#: doubled; ``large_error``: α0, β0, μ0 = 12°, -6°, -20°).
COMPARISON_SCENARIOS = {
    "paper": {},
    "nominal": {"eps_F": 0.0, "eps_M": 0.0, "disturbance_scale": 0.0},
    "eps_minus10": {"eps_F": -0.1, "eps_M": -0.1},
    "disturbance_x2": {"disturbance_scale": 2.0},
    "large_error": {"initial_state_deg": (12.0, -6.0, -20.0, 0.0, 0.0, 0.0)},
}
