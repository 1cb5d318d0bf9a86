"""Summary of a finished campaign: pass rate with its confidence interval, worst
cases (with their seeds, for ``nsvctl replay``), metric histograms and scatters."""

import math
import os

import numpy as np

from .campaign import wilson_interval

__all__ = ["summarize", "format_summary", "campaign_figures"]

#: Metrics shown in the summary and the figures (name, label).
KEY_METRICS = (("alpha_max_deg", "max |α error| after t_skip (deg)"),
               ("beta_max_deg", "max |β error| after t_skip (deg)"),
               ("mu_max_deg", "max |μ error| after t_skip (deg)"),
               ("m_ctrl_sat_fraction", "pitch-moment time in saturation"))


def _worst_error(row):
    values = [row.get(f"{a}_max_deg") for a in ("alpha", "beta", "mu")]
    values = [v for v in values if v is not None]
    return max(values) if values and row.get("finite") else math.inf


def summarize(campaign, rows, worst=5):
    """Summary of campaign rows.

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
    out = {"campaign": campaign.name, "cases": len(rows), "passed": passed,
           "pass_rate": passed / len(rows) if rows else math.nan,
           "ci95": wilson_interval(passed, len(rows)),
           "diverged": sum(r.get("status") == "diverged" for r in rows),
           "raised": sum(r.get("status") == "raised" for r in rows),
           "worst": [{"index": r["index"], "seed": r.get("seed"),
                      "worst_error_deg": _worst_error(r), "reason": r.get("reason", ""),
                      **{k: r.get(k) for k in params}} for r in ranked],
           "metrics": {}}
    for name, _ in KEY_METRICS:
        v = np.array([r[name] for r in rows if r.get("finite") and name in r], dtype=float)
        if v.size:
            out["metrics"][name] = {"median": float(np.median(v)),
                                    "p95": float(np.percentile(v, 95)), "max": float(v.max())}
    return out


def format_summary(summary):
    """The summary as Markdown text."""
    lo, hi = summary["ci95"]
    lines = [f"## Campaign {summary['campaign']}", "",
             f"- cases: {summary['cases']}, passed: {summary['passed']} "
             f"({100 * summary['pass_rate']:.1f} %, 95 % CI {100 * lo:.1f}–{100 * hi:.1f} %)",
             f"- diverged: {summary['diverged']}, raised: {summary['raised']}", "",
             "| metric | median | 95th pct | max |", "|---|---|---|---|"]
    for name, s in summary["metrics"].items():
        lines.append(f"| {name} | {s['median']:.4g} | {s['p95']:.4g} | {s['max']:.4g} |")
    lines += ["", "Worst cases (replay with `nsvctl replay FILE INDEX`):", "",
              "| index | seed | worst error (deg) | parameters | reason |", "|---|---|---|---|---|"]
    for w in summary["worst"]:
        params = ", ".join(f"{k[6:]}={v:.3g}" if isinstance(v, float) else f"{k[6:]}={v}"
                           for k, v in w.items() if k.startswith("param_"))
        lines.append(f"| {w['index']} | {w['seed']} | {w['worst_error_deg']:.4g} | {params} | "
                     f"{w['reason']} |")
    return "\n".join(lines)


def campaign_figures(rows, out, name):
    """Histograms of the key metrics and scatters of each against every varied parameter.

    Returns the list of PNG paths written.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("finite")]
    params = [k for k in (rows[0] if rows else {}) if k.startswith("param_")
              and all(isinstance(r.get(k), (int, float)) for r in rows)]
    paths = []
    fig, axes = plt.subplots(1, len(KEY_METRICS), figsize=(4 * len(KEY_METRICS), 3.2))
    for ax, (metric, label) in zip(np.atleast_1d(axes), KEY_METRICS):
        v = [r[metric] for r in ok if metric in r]
        ax.hist(v, bins=30, color="C0")
        ax.set_xlabel(label, fontsize=8)
        ax.set_ylabel("cases")
    fig.suptitle(f"{name}: metric distributions ({len(ok)} finite of {len(rows)} cases)")
    fig.tight_layout()
    paths.append(os.path.join(out, f"{name}_histograms.png"))
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    if params:
        fig, axes = plt.subplots(len(KEY_METRICS), len(params), squeeze=False,
                                 figsize=(3.2 * len(params), 2.6 * len(KEY_METRICS)))
        for i, (metric, label) in enumerate(KEY_METRICS):
            for j, p in enumerate(params):
                ax = axes[i, j]
                colors = ["C2" if r.get("passed") else "C3" for r in ok]
                ax.scatter([r[p] for r in ok], [r.get(metric, np.nan) for r in ok], s=6,
                           c=colors)
                if i == len(KEY_METRICS) - 1:
                    ax.set_xlabel(p[6:])
                if j == 0:
                    ax.set_ylabel(metric, fontsize=8)
        fig.suptitle(f"{name}: metrics against the varied parameters (green passed, red failed)")
        fig.tight_layout()
        paths.append(os.path.join(out, f"{name}_scatter.png"))
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths
