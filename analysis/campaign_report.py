"""Summary of a finished campaign: pass rate, worst cases, metric histograms and scatters.

The pass rate with its confidence interval, the worst cases with their seeds (for
``nsvctl replay``), histograms and scatters of the metrics.
"""

import math
import os

import numpy as np
from matplotlib.ticker import MaxNLocator

from nsvctl.studies.metrics import metric_label
from nsvctl.studies.plotting import COLORS, OKABE_ITO, figure_axes, label_panels, save_figure

from .campaign import PARAMETERS, wilson_interval

__all__ = ["summarize", "format_summary", "histogram_figure", "scatter_figure", "campaign_figures"]

KEY_METRICS = tuple(
    (name, metric_label(name))
    for name in ("alpha_max_deg", "beta_max_deg", "mu_max_deg", "m_ctrl_sat_fraction")
)
"""Metrics shown in the summary and the figures (name, label: what it is, with its unit)."""
_BOUNDED = ("alpha_max_deg", "beta_max_deg", "mu_max_deg")
"""The metrics the pass criterion ``max_error_deg`` bounds (:class:`campaign.Criteria`)."""


def _worst_error(row):
    values = [row.get(f"{a}_max_deg") for a in ("alpha", "beta", "mu")]
    values = [v for v in values if v is not None]
    return max(values) if values and row.get("finite") else math.inf


def summarize(campaign, rows, worst=5):
    """Summary of campaign rows.

    Parameters
    ----------
    campaign : Campaign
    rows : list of dict
        The result rows (:func:`nsvctl.analysis.campaign.evaluate_batch`).
    worst : int
        How many of the worst cases to list.

    Returns
    -------
    dict
        ``cases``, ``passed``, ``pass_rate``, ``ci95`` (Wilson), ``diverged``
        (runs that diverged), ``raised`` (cases that raised an error, counted
        apart), ``worst`` (rows of the ``worst`` largest tracking errors,
        each with index, seed, parameters and reason) and per key metric its
        median, 95th percentile and max.
    """
    passed = sum(bool(r.get("passed")) for r in rows)
    ranked = sorted(rows, key=_worst_error, reverse=True)[:worst]
    params = [k for k in (rows[0] if rows else {}) if k.startswith("param_")]
    out = {
        "campaign": campaign.name,
        "cases": len(rows),
        "passed": passed,
        "pass_rate": passed / len(rows) if rows else math.nan,
        "ci95": wilson_interval(passed, len(rows)),
        "diverged": sum(r.get("status") == "diverged" for r in rows),
        "raised": sum(r.get("status") == "raised" for r in rows),
        "worst": [
            {
                "index": r["index"],
                "seed": r.get("seed"),
                "worst_error_deg": _worst_error(r),
                "reason": r.get("reason", ""),
                **{k: r.get(k) for k in params},
            }
            for r in ranked
        ],
        "metrics": {},
    }
    for name, _ in KEY_METRICS:
        v = np.array([r[name] for r in rows if r.get("finite") and name in r], dtype=float)
        if v.size:
            out["metrics"][name] = {
                "median": float(np.median(v)),
                "p95": float(np.percentile(v, 95)),
                "max": float(v.max()),
            }
    return out


def format_summary(summary):
    """The summary as Markdown text.

    Parameters
    ----------
    summary : dict
        From :func:`summarize`.

    Returns
    -------
    str
    """
    lo, hi = summary["ci95"]
    lines = [
        f"## Campaign {summary['campaign']}",
        "",
        f"- cases: {summary['cases']}, passed: {summary['passed']} "
        f"({100 * summary['pass_rate']:.1f} %, 95 % CI {100 * lo:.1f}–{100 * hi:.1f} %)",
        f"- diverged: {summary['diverged']}, raised: {summary['raised']}",
        "",
        "| metric | median | 95th pct | max |",
        "|---|---|---|---|",
    ]
    for name, s in summary["metrics"].items():
        lines.append(f"| {name} | {s['median']:.4g} | {s['p95']:.4g} | {s['max']:.4g} |")
    lines += [
        "",
        "Worst cases (replay with `nsvctl replay FILE INDEX`):",
        "",
        "| index | seed | worst error (deg) | parameters | reason |",
        "|---|---|---|---|---|",
    ]
    for w in summary["worst"]:
        params = ", ".join(
            f"{k[6:]}={v:.3g}" if isinstance(v, float) else f"{k[6:]}={v}"
            for k, v in w.items()
            if k.startswith("param_")
        )
        lines.append(
            f"| {w['index']} | {w['seed']} | {w['worst_error_deg']:.4g} | {params} | "
            f"{w['reason']} |"
        )
    return "\n".join(lines)


def _threshold(a, metric, max_error_deg, vertical):
    """The pass threshold on a tracking-error axis: a dashed line, or a note when it lies far
    beyond every case (a line there would squeeze the cases into a corner)."""
    if max_error_deg is None or metric not in _BOUNDED:
        return
    low, high = a.get_xlim() if vertical else a.get_ylim()
    if max_error_deg <= high + (high - low):
        line = a.axvline if vertical else a.axhline
        line(max_error_deg, color=OKABE_ITO["vermillion"], ls="--", lw=1.0, label="pass threshold")
    else:
        a.text(
            1.0,
            1.015,
            f"pass threshold {max_error_deg:g}° " + ("→" if vertical else "↑"),
            transform=a.transAxes,
            ha="right",
            va="bottom",
            fontsize=7,
            color=OKABE_ITO["vermillion"],
        )


def histogram_figure(rows, name, *, ax=None, max_error_deg=None):
    """Histograms of the key metrics over the finite cases, one panel per metric.

    Parameters
    ----------
    rows : list of dict
        Campaign rows.
    name : str
        Campaign name (title).
    ax : array_like of matplotlib.axes.Axes, optional
        One per metric of :data:`KEY_METRICS`.
    max_error_deg : float, optional
        The campaign's pass threshold on the tracking errors
        (:attr:`campaign.Criteria.max_error_deg`), drawn on their panels (or noted
        when it lies far beyond every case).

    Returns
    -------
    matplotlib.figure.Figure
    """
    ok = [r for r in rows if r.get("finite")]
    fig, axes = figure_axes(
        ax,
        (1, len(KEY_METRICS)),
        (4 * len(KEY_METRICS), 3.4),
        dict(left=0.05, bottom=0.2, top=0.82, wspace=0.3),
    )
    for a, (metric, label) in zip(axes[0], KEY_METRICS):
        a.hist([r[metric] for r in ok if metric in r], bins=30, color=COLORS[0])
        a.xaxis.set_major_locator(MaxNLocator(4))  # five-digit ticks must not overlap
        a.yaxis.set_major_locator(MaxNLocator(integer=True))  # cases are whole numbers
        _threshold(a, metric, max_error_deg, vertical=True)
        a.set_xlabel(label, fontsize=8)
        a.set_ylabel("cases")
    label_panels(axes)
    if ax is None:
        fig.suptitle(
            f"Campaign “{name}”: the key metrics over its {len(ok)} finite cases (of {len(rows)})",
            fontsize=10,
        )
    return fig


def scatter_figure(rows, name, *, ax=None, max_error_deg=None):
    """Each key metric against every varied numeric parameter; passed cases in
    bluish green, failed ones in vermillion (Okabe–Ito).

    Parameters
    ----------
    rows : list of dict
    name : str
    ax : array_like of matplotlib.axes.Axes, optional
        Metrics × parameters.
    max_error_deg : float, optional
        The pass threshold on the tracking errors, as in :func:`histogram_figure`.

    Returns
    -------
    matplotlib.figure.Figure or None
        None when no parameter was varied.
    """
    ok = [r for r in rows if r.get("finite")]
    params = [
        k
        for k in (rows[0] if rows else {})
        if k.startswith("param_") and all(isinstance(r.get(k), (int, float)) for r in rows)
    ]
    if not params:
        return None
    fig, axes = figure_axes(
        ax,
        (len(KEY_METRICS), len(params)),
        (3.2 * len(params) + 0.8, 2.6 * len(KEY_METRICS)),
        dict(left=0.12, bottom=0.08, top=0.92, hspace=0.4, wspace=0.35),
    )
    colors = [OKABE_ITO["bluish green"] if r.get("passed") else OKABE_ITO["vermillion"] for r in ok]
    for i, (metric, label) in enumerate(KEY_METRICS):
        for j, p in enumerate(params):
            a = axes[i, j]
            a.scatter([r[p] for r in ok], [r.get(metric, np.nan) for r in ok], s=6, c=colors)
            a.xaxis.set_major_locator(MaxNLocator(5))
            _threshold(a, metric, max_error_deg, vertical=False)
            if i == len(KEY_METRICS) - 1:
                a.set_xlabel(_parameter_label(p[6:]), fontsize=8)
            if j == 0:
                a.set_ylabel(label, fontsize=8)
    label_panels(axes)
    if ax is None:
        fig.suptitle(
            f"Campaign “{name}”: the key metrics against the varied parameters\n"
            "(green: passed, vermillion: failed)",
            fontsize=10,
        )
    return fig


def _parameter_label(name):
    """A varied parameter as a figure labels it: what it is (:data:`campaign.PARAMETERS`)
    and its name, e.g. ``"Mach number of the flight condition (mach)"``."""
    if name not in PARAMETERS:
        return name
    return f"{PARAMETERS[name][0].removeprefix('winged cone: ')} ({name})"


def campaign_figures(rows, out, name, formats=("png",), max_error_deg=None):
    """Write :func:`histogram_figure` and :func:`scatter_figure` into ``out`` (with the pass
    threshold ``max_error_deg`` on the tracking errors, when given).

    Parameters
    ----------
    rows : list of dict
        The result rows.
    out : str
        The folder written into.
    name : str
        The campaign's name, the start of the files' names.
    formats : sequence of str
        Figure formats (``"png"``, ``"pdf"``, ``"svg"``).
    max_error_deg : float, optional
        The pass threshold drawn on the tracking errors (deg).

    Returns
    -------
    list of str
        The paths written (``{name}_histograms.*``, ``{name}_scatter.*``).
    """
    paths = save_figure(
        histogram_figure(rows, name, max_error_deg=max_error_deg),
        os.path.join(out, f"{name}_histograms"),
        formats,
    )
    scatter = scatter_figure(rows, name, max_error_deg=max_error_deg)
    if scatter is not None:
        paths += save_figure(scatter, os.path.join(out, f"{name}_scatter"), formats)
    return paths
