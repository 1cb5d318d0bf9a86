"""Paired per-case comparison: the lost cases apart, the accuracy on the shared cases, the
rank tests' floors, and a bootstrap over seeds and cases that covers what it claims."""

import math

import numpy as np
import pytest
from scipy import stats

from nsvctl.analysis.paired import (
    lost_cases,
    paired_cases,
    paired_table,
    rank_test_floor,
    seed_case_bootstrap,
    signed_rank_floor,
)


def test_rank_test_floor_is_what_the_exact_test_returns_for_fully_separated_groups():
    low, high = [1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]
    one, two = rank_test_floor(4, 4)
    assert (one, two) == (1 / 70, 1 / 35)
    assert stats.mannwhitneyu(
        low, high, alternative="less", method="exact"
    ).pvalue == pytest.approx(one)
    assert stats.mannwhitneyu(low, high, method="exact").pvalue == pytest.approx(two)
    with pytest.raises(ValueError, match=r"n_b=0: must be an integer >= 1"):
        rank_test_floor(4, 0)


@pytest.mark.parametrize("n", [4, 6, 9])
def test_signed_rank_floor_is_the_exact_p_of_all_differences_one_way(n):
    d = np.arange(1.0, n + 1)
    one, two = signed_rank_floor(n)
    assert stats.wilcoxon(d, alternative="greater", method="exact").pvalue == pytest.approx(one)
    assert stats.wilcoxon(d, method="exact").pvalue == pytest.approx(two)
    assert signed_rank_floor(4)[0] > 0.05  # four pairs never reach p < 0.05


def test_a_case_is_lost_when_it_diverged_or_did_worse_than_a_divergence():
    assert lost_cases([1.0, 10.0, 23.0, np.nan, 9.9], 10.0).tolist() == [
        False,
        True,
        True,
        True,
        False,
    ]
    with pytest.raises(ValueError, match=r"lost_at=0: must be > 0"):
        lost_cases([1.0], 0)


def test_paired_comparison_removes_the_survivor_bias_of_unpaired_means():
    """a flies the easy cases 10× better and loses the hard ones; b flies all of them, the
    hard ones badly.  Averaged over its own flown cases b looks 20× worse; paired on the
    cases both fly, the ratio is the true 10×."""
    rng = np.random.default_rng(3)
    hardness = rng.uniform(0.5, 1.5, 60)
    b = hardness * np.exp(rng.normal(0, 0.1, 60))
    hard = np.arange(60) >= 48
    b[hard] = 6.0  # b flies the hard cases, badly
    a = 0.1 * hardness * np.exp(rng.normal(0, 0.1, 60))
    a[hard] = 10.0  # a loses every hard case
    a[3] = 25.0  # and one more, lost but not diverged
    b[7] = 10.0  # b loses one a flies
    r = paired_cases(a, b, lost_at=10.0, n_resamples=2000)
    assert r["lost_a"] == [3] + list(range(48, 60)) and r["lost_b"] == [7]
    assert (r["lost_only_a"], r["lost_only_b"], r["lost_both"]) == (13, 1, 0)
    assert r["loss_p"] == pytest.approx(stats.binomtest(13, 14).pvalue)
    assert r["shared"] == 46 and 3 not in r["shared_index"] and 7 not in r["shared_index"]
    own_b = np.mean(b[~lost_cases(b, 10.0)])
    own_a = np.mean(a[~lost_cases(a, 10.0)])
    assert own_b / own_a > 15  # the unpaired, survivor-biased ratio
    lo, hi = r["ratio_ci"]
    assert lo < 0.1 < hi and hi / lo < 1.3  # the paired one: 10×, tightly
    assert r["geometric_ratio"] == pytest.approx(0.1, rel=0.1)
    assert r["a_better"] == 1.0
    assert r["wilcoxon_p"] < 1e-6 and r["wilcoxon_floor"] == pytest.approx(2 * 0.5**46)
    row = paired_table([("a vs b", r)]).splitlines()[-1]
    assert row.startswith("| a vs b | 60 | 13 / 1 / 0 (") and "| 46 |" in row


def test_paired_comparison_refuses_cases_that_do_not_pair():
    with pytest.raises(
        ValueError,
        match=r"values_a, values_b: must hold the same cases, got "
        r"3 and 2 values",
    ):
        paired_cases([1.0, 2.0, 3.0], [1.0, 2.0], lost_at=10.0)
    with pytest.raises(ValueError, match=r"level=1.5: must be in \(0, 1\)"):
        paired_cases([1.0], [2.0], lost_at=10.0, level=1.5)


def test_two_level_bootstrap_covers_the_mean_over_seeds_and_cases():
    """Seeds shift every case of a tuning by a seed effect (sd 0.5), cases vary by a case
    effect (sd 1): the interval over seeds and cases covers the true mean about as often
    as it says; an interval over the cases alone (one seed row) would miss the seed effect."""
    rng = np.random.default_rng(0)
    hits, widths = [], []
    for _ in range(80):
        case = rng.normal(0, 1, 40)
        seed_effect = rng.normal(0, 0.5, (8, 1))
        values = 2.0 + seed_effect + case + rng.normal(0, 0.1, (8, 40))
        r = seed_case_bootstrap(values, n_resamples=400, seed=1)
        hits.append(r["ci"][0] <= 2.0 <= r["ci"][1])
        widths.append(r["ci"][1] - r["ci"][0])
    assert 0.82 <= np.mean(hits) <= 1.0
    # the same data, difference of two controllers: a lower by 0.7 on every case
    values_b = values + 0.7 + rng.normal(0, 0.5, (8, 1))
    d = seed_case_bootstrap(values, values_b, n_resamples=400)
    assert d["ci"][0] < d["estimate"] < d["ci"][1] < 0 and d["seeds"] == [8, 8]
    assert d["estimate"] == pytest.approx(values.mean() - values_b.mean())
    with pytest.raises(ValueError, match=r"values_a, values_b: must hold the same cases"):
        seed_case_bootstrap(values, values_b[:, :5])
    with pytest.raises(ValueError, match=r"statistic='max': must be 'mean' or 'median'"):
        seed_case_bootstrap(values, statistic="max")
    assert math.isfinite(np.mean(widths))


@pytest.mark.slow
def test_paired_heldout_pairs_the_seeds_of_two_tunings_on_their_held_out_cases(tmp_path):
    """Two tiny two-seed tunings of the same problem (TSM, LQR-AW), paired by the example
    script from their folders alone: one row per pairing of seeds, the floors stated."""
    import subprocess
    import sys
    from pathlib import Path
    from nsvctl.analysis.tune import TuningDefinition, tune_seeds

    campaign = {
        "name": "p",
        "cases": 2,
        "seed": 5,
        "batch_size": 2,
        "t_skip": 2.0,
        "scenario": {"T": 4.0, "dt": 1e-3},
        "vary": {"eps_M": {"dist": "uniform", "low": -0.3, "high": 0.3}},
    }
    tunes = {
        "tsm": {"slow.law.B": {"low": 0.5, "high": 10.0, "log": True}},
        "lqr_aw": {"rate_deg": {"low": 5.0, "high": 50.0, "log": True}},
    }
    for controller, parameters in tunes.items():
        d = TuningDefinition.from_dict(
            {
                **campaign,
                "controller": controller,
                "tune": {
                    "trials": 2,
                    "generation": 2,
                    "startup_trials": 1,
                    "heldout_cases": 3,
                    "seeds": [0, 1],
                    "parameters": parameters,
                },
            }
        )
        tune_seeds(d, str(tmp_path / controller), executor="serial", progress=False, figures=False)
    script = Path(__file__).resolve().parents[1] / "examples" / "paired_heldout.py"
    done = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "tsm"), str(tmp_path / "lqr_aw")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| tsm seed")]
    assert len(rows) == 4 and all("| 3 |" in row for row in rows)
    assert "2 against 2 seeds can give: 0.1667 one-sided, 0.3333 two-sided" in done.stdout
