"""Two controllers compared case by case on the cases they share, with the statistics that fit.

Two controllers flown on the same cases (the held-out cases of two tunings, the cases of
one campaign) are compared here as a referee would: the cases each loses are reported
apart (:func:`paired_cases`), the accuracy only on the cases both fly, paired case by
case (Wilcoxon's signed-rank test, bootstrap intervals over the cases), and a comparison
over tuning seeds with a two-level bootstrap over seeds and cases
(:func:`seed_case_bootstrap`).  :func:`rank_test_floor` and :func:`signed_rank_floor`
give the smallest p-value an exact rank test can return with so few values, which is all
that "p ≈ 0.014 with 4 against 4 seeds" says.
"""

import math

import numpy as np

__all__ = [
    "lost_cases",
    "paired_cases",
    "rank_test_floor",
    "signed_rank_floor",
    "seed_case_bootstrap",
    "paired_table",
]


def _values(name, values):
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size == 0:
        raise ValueError(
            f"{name}: must be a non-empty sequence of per-case values, got shape {values.shape}"
        )
    return values


def lost_cases(values, lost_at):
    """The cases a controller loses: those whose per-case value is not finite or at least
    ``lost_at`` (the failure value a diverged case counts: a finite case that does worse
    than a diverged one is lost too).

    Parameters
    ----------
    values : sequence of float
        Per-case values (e.g. :meth:`nsvctl.analysis.tune.Objective.case_values`).
    lost_at : float
        > 0.

    Returns
    -------
    ndarray of bool
    """
    values = _values("values", values)
    if not lost_at > 0:
        raise ValueError(f"lost_at={lost_at!r}: must be > 0")
    return ~np.isfinite(values) | (values >= lost_at)


def rank_test_floor(n_a, n_b):
    """The smallest p-values of the exact Mann-Whitney (Wilcoxon rank-sum) test of n_a
    against n_b values: one-sided 1 / C(n_a + n_b, n_a), two-sided twice that.

    4 against 4 gives 1/70 = 0.0143 and 1/35 = 0.0286: every value of one group below every
    value of the other is the most the test can show, whatever the margin.

    Parameters
    ----------
    n_a, n_b : int
        The sizes of the two groups (>= 1).

    Returns
    -------
    (float, float)
        One-sided, two-sided.
    """
    for name, n in (("n_a", n_a), ("n_b", n_b)):
        if not (isinstance(n, int) and n >= 1):
            raise ValueError(f"{name}={n!r}: must be an integer >= 1")
    one = 1.0 / math.comb(n_a + n_b, n_a)
    return one, min(1.0, 2 * one)


def signed_rank_floor(n):
    """The smallest p-values of the exact Wilcoxon signed-rank test of n paired
    differences: one-sided 2⁻ⁿ, two-sided twice that (n = 4: 0.0625 and 0.125, so four
    paired seeds can never reach p < 0.05).

    Parameters
    ----------
    n : int
        The number of paired differences (>= 1).

    Returns
    -------
    (float, float)
        One-sided, two-sided.
    """
    if not (isinstance(n, int) and n >= 1):
        raise ValueError(f"n={n!r}: must be an integer >= 1")
    return 0.5**n, min(1.0, 2 * 0.5**n)


def paired_cases(values_a, values_b, lost_at, *, level=0.95, n_resamples=9999, seed=0):
    """Controller a against b on the same cases: lost cases apart, accuracy paired.

    Case i of ``values_a`` and of ``values_b`` must be the same case.  The cases each
    controller loses (:func:`lost_cases`) are counted apart and compared with McNemar's
    exact test (the cases only one of them loses); the accuracy is compared on the cases
    both fly only, case by case: the per-case ratio a / b (its median, its geometric mean
    with a percentile bootstrap interval over the cases, ``scipy.stats.bootstrap``), the
    share of cases a does better, and Wilcoxon's signed-rank test of a - b (two-sided).

    Parameters
    ----------
    values_a, values_b : sequence of float
        Per-case values (lower is better, > 0 where flown), one entry per shared case.
    lost_at : float
        See :func:`lost_cases`.
    level : float
        Of the bootstrap interval, in (0, 1).
    n_resamples : int
        Of the bootstrap.
    seed : int
        Of the bootstrap's generator.

    Returns
    -------
    dict
        ``cases``; ``lost_a``, ``lost_b`` (indices), ``lost_only_a``, ``lost_only_b``,
        ``lost_both`` (counts) and ``loss_p`` (McNemar's exact two-sided p); over the
        ``shared`` cases both fly (count; ``shared_index``): ``mean_a``, ``mean_b``,
        ``median_a``, ``median_b``, ``median_ratio``, ``geometric_ratio`` and
        ``ratio_ci`` (a / b), ``a_better`` (share of cases), ``wilcoxon_p`` and
        ``wilcoxon_floor`` (the smallest two-sided p possible with that many cases).
    """
    from scipy import stats

    a, b = _values("values_a", values_a), _values("values_b", values_b)
    if a.size != b.size:
        raise ValueError(
            f"values_a, values_b: must hold the same cases, got {a.size} and {b.size} values"
        )
    if not 0 < level < 1:
        raise ValueError(f"level={level!r}: must be in (0, 1)")
    lost_a, lost_b = lost_cases(a, lost_at), lost_cases(b, lost_at)
    only_a, only_b = int(np.sum(lost_a & ~lost_b)), int(np.sum(lost_b & ~lost_a))
    out = {
        "cases": int(a.size),
        "lost_a": np.flatnonzero(lost_a).tolist(),
        "lost_b": np.flatnonzero(lost_b).tolist(),
        "lost_only_a": only_a,
        "lost_only_b": only_b,
        "lost_both": int(np.sum(lost_a & lost_b)),
        "loss_p": float(stats.binomtest(only_a, only_a + only_b).pvalue)
        if only_a + only_b
        else 1.0,
        "level": level,
    }
    shared = ~lost_a & ~lost_b
    sa, sb = a[shared], b[shared]
    out.update(shared=int(shared.sum()), shared_index=np.flatnonzero(shared).tolist())
    nan = float("nan")
    out.update(
        mean_a=nan,
        mean_b=nan,
        median_a=nan,
        median_b=nan,
        median_ratio=nan,
        geometric_ratio=nan,
        ratio_ci=(nan, nan),
        a_better=nan,
        wilcoxon_p=nan,
        wilcoxon_floor=nan,
    )
    if not sa.size:
        return out
    out.update(
        mean_a=float(sa.mean()),
        mean_b=float(sb.mean()),
        median_a=float(np.median(sa)),
        median_b=float(np.median(sb)),
        a_better=float(np.mean(sa < sb)),
        wilcoxon_floor=signed_rank_floor(int(sa.size))[1],
    )
    if np.all(sa > 0) and np.all(sb > 0):
        log_ratio = np.log(sa / sb)
        out["median_ratio"] = float(np.exp(np.median(log_ratio)))
        out["geometric_ratio"] = float(np.exp(log_ratio.mean()))
        if log_ratio.size > 1 and np.ptp(log_ratio) > 0:
            ci = stats.bootstrap(
                (log_ratio,),
                np.mean,
                confidence_level=level,
                n_resamples=n_resamples,
                method="percentile",
                random_state=np.random.default_rng(seed),
            ).confidence_interval
            out["ratio_ci"] = (float(np.exp(ci.low)), float(np.exp(ci.high)))
    if np.any(sa != sb):
        out["wilcoxon_p"] = float(stats.wilcoxon(sa, sb).pvalue)
    return out


def seed_case_bootstrap(
    values_a, values_b=None, *, statistic="mean", level=0.95, n_resamples=9999, seed=0
):
    """Interval of a statistic over tuning seeds and cases: a two-level bootstrap.

    ``values_a`` holds one row per tuning seed and one column per case (all seeds flew
    the same cases).  Each resample draws the seeds with replacement, then the cases with
    replacement (the same case columns for every seed, and for ``values_b``), so that both
    the tuning's spread over seeds and the case-sampling variance enter the interval.  With
    ``values_b`` (another controller's seeds on the same cases; its seeds are drawn apart,
    they are other tunings) the statistic is that of a minus that of b.

    Parameters
    ----------
    values_a, values_b : array_like (seeds, cases)
    statistic : {"mean", "median"}
        Over the seeds and cases pooled.
    level : float
    n_resamples : int
    seed : int

    Returns
    -------
    dict
        ``estimate``, ``ci`` (percentile interval), ``level``, ``seeds`` (per controller),
        ``cases``.
    """
    reduce = {"mean": np.mean, "median": np.median}.get(statistic)
    if reduce is None:
        raise ValueError(f"statistic={statistic!r}: must be 'mean' or 'median'")
    if not 0 < level < 1:
        raise ValueError(f"level={level!r}: must be in (0, 1)")
    groups = [np.asarray(v, dtype=float) for v in (values_a, values_b) if v is not None]
    for name, g in zip(("values_a", "values_b"), groups):
        if g.ndim != 2 or g.size == 0:
            raise ValueError(f"{name}: must be a (seeds, cases) array, got shape {g.shape}")
    cases = groups[0].shape[1]
    if any(g.shape[1] != cases for g in groups):
        raise ValueError(
            f"values_a, values_b: must hold the same cases, got {[g.shape[1] for g in groups]}"
        )

    def value(rows, columns):
        parts = [reduce(g[np.ix_(r, columns)]) for g, r in zip(groups, rows)]
        return parts[0] - parts[1] if len(parts) == 2 else parts[0]

    rng = np.random.default_rng(seed)
    draws = np.empty(n_resamples)
    for k in range(n_resamples):
        rows = [rng.integers(0, g.shape[0], g.shape[0]) for g in groups]
        draws[k] = value(rows, rng.integers(0, cases, cases))
    tail = 50 * (1 - level)
    low, high = np.percentile(draws, [tail, 100 - tail])
    estimate = value([np.arange(g.shape[0]) for g in groups], np.arange(cases))
    return {
        "estimate": float(estimate),
        "ci": (float(low), float(high)),
        "level": level,
        "seeds": [g.shape[0] for g in groups],
        "cases": cases,
    }


def paired_table(comparisons):
    """:func:`paired_cases` results as a Markdown table, one row per ``(label, result)``.

    Parameters
    ----------
    comparisons : sequence of (str, dict)
        Labels and :func:`paired_cases` results.

    Returns
    -------
    str
    """
    lines = [
        "| comparison (a vs b) | cases | lost by a only / b only / both (McNemar p) | "
        "flown by both | mean per-case value a / b | per-case ratio a / b: median, "
        "geometric mean (interval) | a better on | Wilcoxon p (floor) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, r in comparisons:
        lo, hi = r["ratio_ci"]
        lines.append(
            f"| {label} | {r['cases']} | {r['lost_only_a']} / {r['lost_only_b']} / "
            f"{r['lost_both']} ({r['loss_p']:.2g}) | {r['shared']} | {r['mean_a']:.3g} / "
            f"{r['mean_b']:.3g} | {r['median_ratio']:.3g}, {r['geometric_ratio']:.3g} "
            f"({lo:.3g}–{hi:.3g}) | {100 * r['a_better']:.0f} % | {r['wilcoxon_p']:.2g} "
            f"({r['wilcoxon_floor']:.2g}) |"
        )
    return "\n".join(lines)
