"""The fair comparison's example tuning files (docs/tuning.md): the three controllers of one
vehicle share everything but the controller, its start and its parameters."""

import os

import pytest

from nsvctl.analysis.tune import load_tuning

EXAMPLES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples")


@pytest.mark.parametrize(
    "pattern,vehicle", [("tune_{}.toml", "paper"), ("tune_wc_{}.toml", "winged-cone")]
)
def test_same_definition_but_the_controller(pattern, vehicle):
    shared = []
    for controller in ("tsm", "lqr", "lqr_aw"):
        data = load_tuning(os.path.join(EXAMPLES, pattern.format(controller))).to_dict()
        assert data["controller"] == controller
        assert data["vehicle"] == vehicle
        for key in ("name", "controller", "gains"):
            data.pop(key, None)
        data["tune"].pop("parameters")
        shared.append(data)
    assert shared[0] == shared[1] == shared[2]


def _fair_comparison():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "fair_comparison", os.path.join(EXAMPLES, "fair_comparison.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_servo60_and_aft_cg_comparisons_share_everything_but_the_controller():
    fair = _fair_comparison()
    for options in ({"servo60": True}, {"cg_aft": 2.0, "statistic": "mean"}):
        controllers = (
            ("tsm", "st", "lqr_aw") if options.get("servo60") else ("tsm", "lqr", "lqr_aw")
        )
        shared = []
        for definition in fair.definitions(controllers, "winged-cone", **options).values():
            data = definition.to_dict()
            assert data["scenario"].get("cg_aft") == options.get("cg_aft")
            assert data["tune"]["objective"]["statistic"] == options.get("statistic", "quantile")
            for key in ("name", "controller", "gains"):
                data.pop(key, None)
            data["options"].pop("law", None)
            data["tune"].pop("parameters")
            shared.append(data)
        assert shared[0] == shared[1] == shared[2]
    with pytest.raises(ValueError, match="cg_aft"):
        fair.definitions(["tsm"], "winged-cone", cg_aft=float("nan"))
    with pytest.raises(SystemExit, match="no tune_wc_lqr_servo60.toml"):
        fair.definitions(["lqr"], "winged-cone", servo60=True)


def test_every_tuning_gets_the_constraint_margin_and_keeps_its_held_out_limits():
    fair = _fair_comparison()
    plain = fair.definitions(["tsm", "lqr_aw"], "winged-cone")
    margin = fair.definitions(["tsm", "lqr_aw"], "winged-cone", constraint_margin=0.9)
    for key in plain:
        assert plain[key].constraint_margin == 1.0 and margin[key].constraint_margin == 0.9
        assert margin[key].constraints == plain[key].constraints  # the held-out limits
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="tune.constraint_margin"):
            fair.definitions(["lqr_aw"], "winged-cone", constraint_margin=bad)


@pytest.mark.parametrize("value, rule", [("1.5", "must be in (0, 1]"), ("0", "must be > 0")])
def test_a_bad_constraint_margin_is_one_line_and_exit_2(value, rule):
    done = _run_example("fair_comparison.py", "--constraint-margin", value, "--out", os.devnull)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert f"tune.constraint_margin={float(value)!r}" in done.stderr and rule in done.stderr


def _run_example(name, *args):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, os.path.join(EXAMPLES, name), *args], capture_output=True, text=True
    )


@pytest.mark.slow
def test_the_best_so_far_table_ends_at_the_tuners_best(tmp_path):
    from test_tune import definition

    from nsvctl.analysis.tune import tune

    result = tune(
        definition(trials=4), str(tmp_path / "t"), executor="serial", progress=False, figures=False
    )
    done = _run_example("best_so_far.py", str(tmp_path / "t"))
    assert done.returncode == 0, done.stderr
    row = done.stdout.splitlines()[2].split(" | ")
    assert row[2] == "4"  # trials
    assert float(row[4].split(" / ")[-1].rstrip("*")) == pytest.approx(
        result.best["value"], rel=1e-3
    )
    assert int(row[5]) == result.best["trial"]


def test_the_best_so_far_table_refuses_a_folder_without_tunings(tmp_path):
    done = _run_example("best_so_far.py", str(tmp_path))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "no summary.json" in done.stderr
    (tmp_path / "seed-0").mkdir()  # a seed's tuning still running
    done = _run_example("best_so_far.py", str(tmp_path))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "seed-0" in done.stderr and "no summary.json" in done.stderr
