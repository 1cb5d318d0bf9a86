"""Bad inputs are refused where they enter, with one line naming what is wrong.

The command line is run in-process through :func:`nsvctl.cli.main` (exit code
2, stderr one line naming the option, parameter, key or file), a few through a
subprocess to prove no traceback is printed; the Python API raises
`ValueError` naming the parameter.  Nothing here simulates: every refusal
happens before a run starts.
"""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
import yaml

from nsvctl.cli import main
from nsvctl.blocks.params import CascadeOptions, LoopGains, SaturationLimits
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import load_result
from nsvctl.analysis.campaign import Campaign, load_campaign
from nsvctl.analysis.executors import run_campaign
from nsvctl.studies.paper import run_paper
from nsvctl.engine.batch import simulate_batch
from nsvctl.studies.scenario_batch import scenario_batch
import nsvctl
from nsvctl import validate

#: A campaign that would run in well under a second, mutated by each bad case.
BASE = {
    "name": "bad",
    "cases": 2,
    "seed": 1,
    "batch_size": 1,
    "t_skip": 0.5,
    "scenario": {"T": 1.0, "dt": 1e-3},
    "vary": {"eps_F": {"dist": "uniform", "low": -0.3, "high": 0.3}},
}

#: Cheap options so that a refusal that failed would not run for long.
PAPER = [
    "paper",
    "--T",
    "1",
    "--t-skip",
    "0.5",
    "--gains",
    "tuned",
    "--delta",
    "saturation",
    "--no-figures",
]


def refused(capsys, argv, *names):
    """Run the CLI: exit code 2, one line on stderr that names every one of ``names``."""
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"nsvctl {argv[0]}: error: "), err
    for name in names:
        assert str(name) in lines[0], (name, err)
    return lines[0]


@pytest.fixture
def plain_file(tmp_path):
    path = tmp_path / "a_file"
    path.write_text("user data\n")
    return path


# --- paper, bounds, compare options ----------------------------------------------------------


@pytest.mark.parametrize(
    "extra, names",
    [
        (["--dt", "-1e-3"], ["--dt", "-1e-3", "must be > 0"]),
        (["--dt", "0"], ["--dt", "must be > 0"]),
        (["--dt", "abc"], ["--dt", "'abc'", "must be a number"]),
        (["--dt", "nan"], ["--dt", "must be finite"]),
        (["--dt", "-inf"], ["--dt", "must be finite"]),
        (["--T", "-5"], ["--T", "must be > 0"]),
        (["--T", "abc"], ["--T", "must be a number"]),
        (["--T", "5", "--t-skip", "5"], ["t_skip=5.0", "must be < T"]),
        (["--T", "1e5", "--t-skip", "5"], ["T=100000.0", "GiB", "signals", "steps", "8 bytes"]),
        (["--t-skip", "-1"], ["--t-skip", "must be >= 0"]),
        (["--t-skip", "x"], ["--t-skip", "must be a number"]),
        (["--dt", "2"], ["Scenario.dt=2.0", "must be <= T"]),
        (["--gains", "best"], ["--gains", "'best'"]),
        (["--delta", "foo"], ["--delta", "'foo'"]),
        (["--method", "rk45"], ["--method", "'rk45'"]),
        (["--engine", "warp"], ["--engine", "'warp'"]),
        (["--vehicle", "x15"], ["--vehicle", "'x15'", "winged-cone"]),
        # a c.g. 1000 km aft: outside the 60.96 m vehicle
        (
            ["--vehicle", "winged-cone", "--cg-aft", "1e6"],
            ["--cg-aft", "'1e6'", "inside the vehicle", "60.96 m"],
        ),
        (["--bogus"], ["--bogus"]),
    ],
)
def test_paper_options(capsys, tmp_path, extra, names):
    refused(capsys, PAPER + ["--out", tmp_path / "out"] + extra, *names)
    assert not (tmp_path / "out" / "tuned-saturation" / "timeseries.csv").exists()


def test_paper_out_is_a_file(capsys, plain_file):
    refused(capsys, PAPER + ["--out", plain_file], "out=", str(plain_file), "is a file")
    assert plain_file.read_text() == "user data\n"  # never overwritten


def test_paper_out_cannot_be_created(capsys, plain_file):
    refused(capsys, PAPER + ["--out", plain_file / "sub"], "out=", "cannot be created")


@pytest.mark.parametrize(
    "extra, names",
    [
        (["--t0", "abc"], ["--t0", "'abc'"]),
        (["--t0", "-1"], ["--t0", "must lie in the run"]),
        (["--t0", "1e9"], ["--t0", "must lie in the run"]),
        (["--phi", "-1"], ["--phi", "must be >= 0"]),
        (["--tau-d", "-0.1"], ["--tau-d", "must be >= 0"]),
        (["--sigma0", "1", "2", "3"], ["--sigma0"]),
        (["--sigma0", "1", "2", "3", "4", "5", "nan"], ["--sigma0", "must be finite"]),
        (["--T", "0"], ["--T", "must be > 0"]),
        (["--dt", "-1"], ["--dt", "must be > 0"]),
        (["--gains", "x"], ["--gains", "'x'"]),
    ],
)
def test_bounds_options(capsys, extra, names):
    refused(capsys, ["bounds", "--T", "0.5"] + extra, *names)


def test_bounds_out_in_a_folder_that_cannot_exist(capsys, plain_file):
    refused(
        capsys, ["bounds", "--T", "0.5", "--out", plain_file], "--out", str(plain_file), "is a file"
    )


@pytest.mark.parametrize(
    "extra, names",
    [
        (["--T", "10", "--t-skip", "40"], ["--t-skip=40.0", "must be < --T=10.0"]),
        (["--dt", "-1"], ["--dt", "must be > 0"]),
        (["--T", "abc"], ["--T", "must be a number"]),
        (["--scenarios", "nope"], ["--scenarios", "'nope'"]),
        (["--controllers", "pid"], ["--controllers", "'pid'"]),
        (["--vehicle", "x15"], ["--vehicle", "'x15'"]),
        (
            ["--vehicle", "winged-cone", "--cg-aft", "-61"],
            ["--cg-aft", "'-61'", "inside the vehicle"],
        ),
    ],
)
def test_compare_options(capsys, tmp_path, extra, names):
    refused(
        capsys,
        ["compare", "--T", "1", "--t-skip", "0.5", "--no-figures", "--out", tmp_path / "c"] + extra,
        *names,
    )


def test_compare_out_is_a_file(capsys, plain_file):
    refused(
        capsys,
        ["compare", "--T", "1", "--t-skip", "0.5", "--out", plain_file],
        str(plain_file),
        "is a file",
    )


# --- campaign files ---------------------------------------------------------------------------


def definition(tmp_path, changes=(), drop=(), name="c.yaml"):
    """A YAML campaign file: BASE with ``changes`` (dotted keys) and without ``drop``."""
    data = yaml.safe_load(yaml.safe_dump(BASE))
    for key, value in dict(changes).items():
        *parents, last = key.split(".")
        node = data
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    for key in drop:
        data.pop(key)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


BAD_DEFINITIONS = [
    ({"cases": 0}, ["Campaign.cases=0", "must be an integer >= 1"]),
    ({"cases": "3"}, ["Campaign.cases='3'", "must be an integer"]),
    ({"cases": 2.5}, ["Campaign.cases=2.5", "must be an integer"]),
    ({"seed": -1}, ["Campaign.seed=-1", ">= 0"]),
    ({"seed": True}, ["Campaign.seed=True", "must be an integer"]),
    ({"name": "../x"}, ["Campaign.name='../x'", "bare file name"]),
    ({"name": "a/b"}, ["Campaign.name='a/b'", "bare file name"]),
    ({"name": ""}, ["Campaign.name=''", "bare file name"]),
    ({"name": 5}, ["Campaign.name=5", "must be a string"]),
    ({"batch_size": 0}, ["Campaign.batch_size=0"]),
    ({"gains": "best"}, ["Campaign.gains='best'", "must be one of"]),
    ({"controller": "pid"}, ["Campaign.controller='pid'", "must be one of"]),
    ({"t_skip": 1.0}, ["Campaign.t_skip=1.0", "must be < scenario.T=1.0"]),
    ({"t_skip": -1}, ["Campaign.t_skip=-1", "must be >= 0"]),
    ({"t_skip": "0.5"}, ["Campaign.t_skip='0.5'", "must be a real number"]),
    ({"colour": "red"}, ["unknown keys ['colour']"]),
    ({"scenario.T": "1.0"}, ["scenario.T='1.0'", "must be a real number"]),
    ({"scenario.dt": -1.0}, ["scenario.dt=-1.0", "must be > 0"]),
    ({"scenario.dtt": 1.0}, ["scenario: unknown keys ['dtt']"]),
    ({"scenario.method": "rk45"}, ["scenario.method='rk45'"]),
    ({"scenario.initial_state_deg": [1, 2]}, ["scenario.initial_state_deg", "6 values"]),
    (
        {"scenario.initial_state_deg": ["1", 0, 0, 0, 0, 0]},
        ["scenario.initial_state_deg='1'", "must be a real number"],
    ),
    ({"scenario": 3}, ["scenario=3", "must be a table"]),
    ({"options.phi": "0.1"}, ["options.phi='0.1'", "must be a real number"]),
    ({"options.delta": "foo"}, ["options.delta='foo'", "must be one of"]),
    ({"options.tau_c": 0}, ["options.tau_c=0", "must be > 0"]),
    ({"options.speed": 1}, ["options: unknown keys ['speed']"]),
    ({"criteria": [1]}, ["criteria=[1]", "must be a table"]),
    ({"criteria.colour": 1}, ["criteria: unknown keys ['colour']"]),
    ({"criteria.require_finite": "no"}, ["criteria.require_finite='no'", "true or false"]),
    ({"criteria.moments_within_limits": 1}, ["criteria.moments_within_limits=1", "true or false"]),
    ({"criteria.max_error_deg": -1}, ["criteria.max_error_deg=-1", "must be > 0"]),
    ({"vary": [1]}, ["vary=[1]", "must be a table"]),
    ({"vary.mass": 1.0}, ["vary.mass: unknown parameter"]),
    ({"vary.eps_F": {"dist": "triangle"}}, ["vary.eps_F.dist='triangle'", "must be one of"]),
    ({"vary.eps_F": {"dist": "uniform", "low": 0}}, ["vary.eps_F.high", "required"]),
    ({"vary.eps_F": {"dist": "uniform", "low": 1, "high": 0}}, ["vary.eps_F.low=1", "low <= high"]),
    (
        {"vary.eps_F": {"dist": "uniform", "low": "a", "high": 0}},
        ["vary.eps_F.low='a'", "must be a real number"],
    ),
    (
        {"vary.eps_F": {"dist": "uniform", "low": 0, "high": 1, "mean": 0}},
        ["vary.eps_F: unknown keys ['mean']"],
    ),
    (
        {"vary.eps_F": {"dist": "uniform", "low": -2, "high": 0}},
        ["vary.eps_F", "-2", "eps_F=-2.0", "must be > -1"],
    ),
    ({"vary.eps_F": "0.1"}, ["vary.eps_F", "eps_F='0.1'", "must be a real number"]),
    ({"vary.eps_F": {"dist": "normal", "mean": 0, "std": 0}}, ["vary.eps_F.std=0", "must be > 0"]),
    (
        {"vary.inertia_scale": {"dist": "uniform", "low": 0, "high": 1}},
        ["vary.inertia_scale", "inertia_scale=0.0", "must be > 0"],
    ),
    (
        {"vary.moment_limit_scale": {"dist": "choice", "values": [1.0, -1.0]}},
        ["vary.moment_limit_scale", "moment_limit_scale=-1.0", "must be > 0"],
    ),
    (
        {"vary.gains": {"dist": "choice", "values": ["tuned", "best"]}},
        ["vary.gains", "gains='best'", "must be one of"],
    ),
    ({"vary.controller": {"values": ["tsm", "pid"]}}, ["vary.controller", "controller='pid'"]),
    ({"vary.phi": {"values": ["a"]}}, ["vary.phi", "options.phi='a'"]),
    ({"vary.phi": {"dist": "choice", "values": []}}, ["vary.phi.values=()", "at least one"]),
    ({"vary.phi": {"dist": "choice", "values": 3}}, ["vary.phi.values=3", "must be a list"]),
    ({"vehicle": "x15"}, ["Campaign.vehicle='x15'", "must be one of"]),
    (
        {"scenario.vehicle_model": "winged-cone"},
        ["scenario.vehicle_model", "set the campaign's vehicle"],
    ),
    (
        {"vary.mach": {"dist": "uniform", "low": 6, "high": 8}},
        ["vary.mach", "mach=6.0: only for vehicle_model='winged-cone'"],
    ),
    (
        {"vehicle": "winged-cone", "vary.mach": {"dist": "uniform", "low": 2, "high": 8}},
        ["vary.mach", "scenario.mach=2.0", "4 <= Mach <= 24"],
    ),
    (
        {"vehicle": "winged-cone", "options.actuation": "rockets"},
        ["options.actuation='rockets'", "must be one of"],
    ),
    (
        {"vehicle": "winged-cone", "vary.alpha0_deg": {"dist": "uniform", "low": -3, "high": 3}},
        ["vary.alpha0_deg", "α0=-3.0°", "0° <= α <= 12°"],
    ),
]


@pytest.mark.parametrize("changes, names", BAD_DEFINITIONS)
def test_bad_campaign_file(capsys, tmp_path, changes, names):
    path = definition(tmp_path, changes)
    refused(
        capsys,
        ["campaign", path, "--out", tmp_path / "out", "--executor", "serial"],
        str(path),
        *names,
    )
    assert not (tmp_path / "out").exists()  # refused at load time, before any file
    assert not (tmp_path / "x.jsonl").exists()  # name = "../x" wrote nothing outside --out


@pytest.mark.parametrize("key", ["cases", "seed"])
def test_cases_and_seed_are_required(capsys, tmp_path, key):
    path = definition(tmp_path, drop=[key])
    refused(capsys, ["campaign", path], str(path), f"missing required keys ['{key}']")


@pytest.mark.parametrize(
    "name, text, names",
    [
        ("empty.yaml", "", ["empty.yaml", "is empty"]),
        ("empty.toml", "", ["empty.toml", "is empty"]),
        ("bad.yaml", "a: [1, 2\n", ["bad.yaml", "not valid YAML", "line"]),
        ("bad.toml", "name = \n", ["bad.toml", "not valid TOML", "line 1"]),
        ("list.yaml", "- 1\n- 2\n", ["list.yaml", "must be a table of keys"]),
        ("text.yaml", "just words\n", ["text.yaml", "must be a table of keys"]),
        ("c.txt", "cases = 3\n", ["c.txt", "must end in .toml, .yaml or .yml"]),
        (
            "t.toml",
            'name = "t"\ncases = 2\nseed = 1\nt_skip = 0.5\n[scenario]\nT = "1.0"\n',
            ["t.toml", "scenario.T='1.0'", "must be a real number"],
        ),
        (
            "b.toml",
            'name = "b"\ncases = 2\nseed = 1\nt_skip = 0.5\n[scenario]\nT = 1.0\n'
            '[criteria]\nrequire_finite = "no"\n',
            ["criteria.require_finite='no'"],
        ),
        ("binary.toml", "\udcff", ["binary.toml", "not valid TOML"]),
    ],
)
def test_malformed_campaign_files(capsys, tmp_path, name, text, names):
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8", "surrogateescape"))
    refused(capsys, ["campaign", path], *names)


def test_missing_campaign_file(capsys, tmp_path):
    refused(
        capsys, ["campaign", tmp_path / "nope.toml"], "campaign file=", "nope.toml", "no such file"
    )


def test_campaign_file_is_a_folder(capsys, tmp_path):
    (tmp_path / "d.toml").mkdir()
    refused(capsys, ["campaign", tmp_path / "d.toml"], "d.toml", "not a regular file")


@pytest.mark.parametrize(
    "extra, names",
    [
        (["--workers", "0"], ["--workers", "'0'", "must be an integer >= 1"]),
        (["--workers", "1.5"], ["--workers", "'1.5'", "must be an integer"]),
        (["--workers", "abc"], ["--workers", "must be an integer"]),
        (["--executor", "gpu"], ["--executor", "'gpu'"]),
        (["--scheduler", "nonsense"], ["--scheduler='nonsense'", "cannot reach"]),
    ],
)
def test_campaign_options(capsys, tmp_path, extra, names):
    refused(capsys, ["campaign", definition(tmp_path), "--out", tmp_path / "out"] + extra, *names)
    assert not (tmp_path / "out").exists()


def test_campaign_out_is_a_file(capsys, tmp_path, plain_file):
    refused(
        capsys,
        ["campaign", definition(tmp_path), "--executor", "serial", "--out", plain_file],
        "out=",
        str(plain_file),
        "is a file",
    )
    assert plain_file.read_text() == "user data\n"


def test_campaign_out_cannot_be_created(capsys, tmp_path, plain_file):
    refused(
        capsys,
        ["campaign", definition(tmp_path), "--executor", "serial", "--out", plain_file / "sub"],
        "out=",
        "cannot be created",
    )


def test_unreachable_scheduler_fails_fast_and_leaves_no_file(capsys, tmp_path):
    out = tmp_path / "out"
    refused(
        capsys,
        ["campaign", definition(tmp_path), "--out", out, "--scheduler", "tcp://127.0.0.1:1"],
        "--scheduler='tcp://127.0.0.1:1'",
        "cannot reach",
        "within 5 s",
    )
    assert not out.exists()


@pytest.mark.parametrize(
    "index, names",
    [
        ("-1", ["index", "'-1'", "must be an integer >= 0"]),
        ("abc", ["index", "must be an integer"]),
        ("99", ["index=99", "must be in [0, 2)"]),
    ],
)
def test_replay_index(capsys, tmp_path, index, names):
    refused(capsys, ["replay", definition(tmp_path), index], *names)


def test_replay_out_is_a_file(capsys, tmp_path, plain_file):
    refused(
        capsys, ["replay", definition(tmp_path), "0", "--out", plain_file], "--out=", "is a file"
    )


# --- through a subprocess: no traceback -------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["paper", "--dt", "-1e-3"],
        ["bounds", "--t0", "abc"],
        pytest.param(["campaign", "missing.toml"], marks=pytest.mark.slow),
        pytest.param(["campaign", "bad.yaml"], marks=pytest.mark.slow),
    ],
)
def test_no_traceback_from_the_command(tmp_path, argv):
    (tmp_path / "bad.yaml").write_text("a: [1, 2\n")
    proc = subprocess.run(
        [sys.executable, "-m", "nsvctl"] + argv,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert proc.stderr.startswith(f"nsvctl {argv[0]}: error: ")


# --- the Python API ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make, names",
    [
        (lambda: Scenario(T="1.0"), ["Scenario.T='1.0'", "must be a real number"]),
        (lambda: Scenario(dt=True), ["Scenario.dt=True", "must be a real number"]),
        (lambda: Scenario(disturbance_scale=float("nan")), ["Scenario.disturbance_scale"]),
        (lambda: CascadeOptions(phi="0.1"), ["CascadeOptions.phi='0.1'"]),
        (lambda: CascadeOptions(delta="foo"), ["CascadeOptions.delta='foo'", "must be one of"]),
        (lambda: CascadeOptions(rate_limit_deg=[20, "x"]), ["CascadeOptions.rate_limit_deg='x'"]),
        (lambda: SaturationLimits(upper="1", lower=-1), ["SaturationLimits.upper='1'"]),
        (
            lambda: LoopGains.from_values(K=-1, Lambda=1, Gamma=1, M=1, W=1, theta=1, B=1, L=1),
            ["ObserverGains.K=-1", "must be > 0"],
        ),
        (lambda: Campaign(name="a/b", cases=1, seed=0), ["Campaign.name='a/b'"]),
        (
            lambda: Campaign(cases=1, seed=0, criteria={"require_finite": "no"}),
            ["criteria.require_finite='no'"],
        ),
        (lambda: load_campaign("nope.toml"), ["campaign file='nope.toml'", "no such file"]),
        (lambda: validate.check_integer("n", 2.0), ["n=2.0", "must be an integer"]),
        (lambda: validate.check_file_name("name", ".."), ["name='..'"]),
        (lambda: validate.check_choice("kind", "x", ["a", "b"]), ["kind='x'", "['a', 'b']"]),
        (lambda: nsvctl.WingedCone(altitude=1e6), ["WingedCone.altitude=1000000.0", "atmosphere"]),
        (lambda: nsvctl.WingedCone(thrust=-1.0), ["WingedCone.thrust=-1.0", ">= 0"]),
        (
            lambda: nsvctl.WingedCone(cg_aft=1e6),
            ["WingedCone.cg_aft=1000000.0", "inside the vehicle: |cg_aft| < 60.96 m"],
        ),
        (
            lambda: Scenario(vehicle_model="winged-cone", cg_aft=60.96),
            ["Scenario.cg_aft=60.96", "inside the vehicle"],
        ),
        (lambda: nsvctl.WingedCone(translational="yes"), ["WingedCone.translational='yes'"]),
        (lambda: nsvctl.SurfaceActuators(wn=0.0), ["SurfaceActuators.wn=0.0", "must be > 0"]),
        (lambda: CascadeOptions(allocation_weights=(1, 2)), ["allocation_weights", "3 weights"]),
        (
            lambda: nsvctl.nsv_cascade(options=CascadeOptions(actuation="surfaces")),
            ["actuation='surfaces'", "needs a WingedCone"],
        ),
        (
            lambda: Scenario(vehicle_model="winged-cone", initial_state_deg=(14, 0, 0, 0, 0, 0)),
            ["α0=14.0°", "0° <= α <= 12°"],
        ),
    ],
)
def test_api_refuses_with_the_parameter_name(make, names):
    with pytest.raises(ValueError) as info:
        make()
    for name in names:
        assert name in str(info.value)
    assert "\n" not in str(info.value)


def test_campaign_without_cases_or_seed_is_a_type_error():
    with pytest.raises(TypeError, match="cases"):
        Campaign(seed=0)


@pytest.mark.parametrize(
    "kwargs, names",
    [
        (dict(executor="gpu"), ["executor='gpu'"]),
        (dict(workers=0), ["workers=0", ">= 1"]),
        (dict(workers="2"), ["workers='2'", "must be an integer"]),
    ],
)
def test_run_campaign_arguments(tmp_path, kwargs, names):
    with pytest.raises(ValueError) as info:
        run_campaign(Campaign.from_dict(BASE), str(tmp_path / "out"), progress=False, **kwargs)
    for name in names:
        assert name in str(info.value)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "kwargs, names",
    [
        (dict(t_skip=1.0), ["t_skip=1.0", "must be < T=1.0"]),
        (dict(t_skip=0.5, memory_limit=1000), ["GiB", "signals", "steps", "limit"]),
        (dict(t_skip=0.5, gains=["best"]), ["gains='best'"]),
        (dict(t_skip=0.5, deltas=["foo"]), ["delta='foo'"]),
    ],
)
def test_run_paper_refuses_before_simulating(tmp_path, kwargs, names):
    with pytest.raises(ValueError) as info:
        run_paper(
            str(tmp_path / "p"), scenario=Scenario(T=1.0), figures=False, verbose=False, **kwargs
        )
    for name in names:
        assert name in str(info.value)


def test_load_result_names_the_file(tmp_path):
    with pytest.raises(ValueError, match="timeseries.parquet: cannot be read"):
        load_result(str(tmp_path))


def test_load_result_refuses_a_file_that_is_not_parquet(tmp_path):
    (tmp_path / "timeseries.parquet").write_text("time_s,alpha_deg\n0,1,2\n")
    with pytest.raises(ValueError, match="timeseries.parquet: not a Parquet file"):
        load_result(str(tmp_path))


@pytest.fixture(scope="module")
def two_cases():
    return scenario_batch([Scenario(T=0.2), Scenario(T=0.2, eps_F=0.1)])


@pytest.mark.parametrize(
    "change, names",
    [
        (lambda b: dict(params=b.params[:, :-7]), ["CaseBatch.params", "(2, 167)", "(2, 174)"]),
        (lambda b: dict(params=b.params[:1]), ["CaseBatch.params", "(1, 174)", "2 cases"]),
        (lambda b: dict(params=b.params[0]), ["CaseBatch.params", "(174,)"]),
        (
            lambda b: dict(params=b.params.astype(np.float32)),
            ["CaseBatch.params", "float32", "float64"],
        ),
        (lambda b: dict(params=b.params.astype(complex)), ["CaseBatch.params", "complex128"]),
        (lambda b: dict(params=b.params.tolist()), ["CaseBatch.params", "list", "ndarray"]),
        (
            lambda b: dict(initial_state=b.initial_state[:, :-1]),
            ["CaseBatch.initial_state", "(2, 26)", "(2, 27)"],
        ),
        (
            lambda b: dict(initial_state=b.initial_state.astype(np.int64)),
            ["CaseBatch.initial_state", "int64"],
        ),
        (
            lambda b: dict(moment_limits=b.moment_limits[:1]),
            ["CaseBatch.moment_limits", "1", "2 cases"],
        ),
        (lambda b: dict(dt=0.0), ["CaseBatch.dt=0.0", "> 0"]),
        (lambda b: dict(method="rk45"), ["CaseBatch.method='rk45'"]),
    ],
)
def test_a_batch_refuses_arrays_of_the_wrong_shape_or_dtype_when_made(two_cases, change, names):
    """A CaseBatch whose parameter matrix had 7 columns too few ran to "completed", each
    case reading past the end of its row."""
    with pytest.raises(ValueError) as info:
        dataclasses.replace(two_cases, **change(two_cases))
    for name in names:
        assert name in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("field", ["params", "initial_state"])
def test_simulate_batch_refuses_a_batch_edited_after_it_was_made(two_cases, field):
    """The arrays of a batch can be written in place: simulate_batch checks them again
    before anything compiles or runs."""
    batch = dataclasses.replace(two_cases, **{field: getattr(two_cases, field).copy()})
    getattr(batch, field)[1, 3] = np.nan
    with pytest.raises(ValueError, match=rf"CaseBatch.{field}: case 1 .*must be finite"):
        simulate_batch(batch, metrics_only=True, t_skip=0.1)
