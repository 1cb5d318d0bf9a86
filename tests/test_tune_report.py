"""The tuning figures: the objective labelled with its unit, an infeasible start marked,
and a Pareto front of feasible trials only."""

import numpy as np

from nsvctl.analysis.tune import Objective, TuningResult
from nsvctl.analysis.tune_report import (
    convergence_figure,
    objective_label,
    pareto_figure,
    pareto_front,
)


def _result():
    # Trial 0 (the start) breaks a constraint; trial 2 breaks one too while it dominates
    # every other trial (least tracking, effort and chattering): it is no candidate.
    rows = [
        (0, True, False, 0.9, 30.0, 50.0),
        (1, False, True, 0.5, 40.0, 20.0),
        (2, False, False, 0.1, 5.0, 1.0),
        (3, False, True, 0.3, 60.0, 30.0),
        (4, False, True, 0.7, 20.0, 10.0),
        (5, False, True, 0.6, 50.0, 40.0),
    ]
    history, best = [], None
    for trial, start, feasible, tracking, effort_kNm, chatter_MNmps in rows:
        if feasible and (best is None or tracking < best):
            best = tracking
        history.append(
            {
                "trial": trial,
                "start": start,
                "feasible": feasible,
                "value": tracking,
                "tracking": tracking,
                "effort": effort_kNm * 1e3,
                "chatter": chatter_MNmps * 1e6,
                "best_value": best,
            }
        )
    objective = Objective()
    definition = {
        "name": "t",
        "tune": {
            "objective": {
                "metrics": list(objective.metrics),
                "statistic": "quantile",
                "quantile": 0.95,
            }
        },
    }
    return TuningResult(definition, history, history[3], {})


def test_objective_label_states_the_statistic_metrics_and_unit():
    definition = _result().definition
    assert objective_label(definition) == (
        "objective (°)\n95 % quantile over the cases of\nRMS α error + RMS β error + RMS μ error"
    )
    definition["tune"]["objective"].update(metrics=["l_ctrl_chatter_Nmps"], statistic="mean")
    assert objective_label(definition) == (
        "objective (N·m/s)\nmean over the cases of\nchattering of roll moment l (RMS rate)"
    )


def test_convergence_figure_marks_an_infeasible_start():
    result = _result()
    ax = convergence_figure(result).axes[0]
    assert ax.get_ylabel() == objective_label(result.definition)
    (start,) = [ln for ln in ax.lines if ln.get_label().startswith("start")]
    assert start.get_label() == "start (constraint not met)"
    assert start.get_markerfacecolor() == "white"  # hollow, as the other infeasible trials
    assert list(start.get_xdata()) == [0]


def test_pareto_front_holds_only_feasible_trials():
    result = _result()
    fig = pareto_figure(result)
    feasible = {r["trial"] for r in result.history if r["feasible"]}
    for ax, key, scale in zip(fig.axes, ("effort", "chatter"), (1e-3, 1e-6)):
        (front,) = [ln for ln in ax.lines if ln.get_label() == "Pareto front"]
        points = {(r[key] * scale, r["tracking"]): r["trial"] for r in result.history}
        on_front = {points[p] for p in zip(front.get_xdata(), front.get_ydata())}
        assert on_front and on_front <= feasible
        xy = np.array([[r[key] * scale, r["tracking"]] for r in result.history if r["feasible"]])
        assert len(on_front) == len(pareto_front(xy))
        (start,) = [ln for ln in ax.lines if ln.get_label().startswith("start")]
        assert start.get_label() == "start (constraint not met)"
    assert fig.axes[0].get_ylabel() == objective_label(result.definition)
