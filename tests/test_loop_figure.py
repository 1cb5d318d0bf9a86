"""nsvctl.loop_figure: a figure of any §3 loop's response, its signals found by name."""

import numpy as np
import numba
import control
import pytest
from matplotlib.figure import Figure

import nsvctl


@numba.njit
def _F(x, out):
    out[0] = -np.sin(x[0])


@numba.njit
def _G(x, out):
    out[0, 0] = 2.0 + np.cos(x[0])


GAINS = nsvctl.LoopGains.from_values(
    K=20, Lambda=1.0, Gamma=0.5, M=10, W=0.5, theta=0.5, B=3, L=0.5
)
LIMITS = nsvctl.SaturationLimits(upper=1.5, lower=-1.0)
T = nsvctl.time_grid(3.0, 1e-3)
U = np.vstack([0.5 * np.sin(T), 0.5 * np.cos(T), 0.3 + 0.2 * np.sin(2 * T)])


@pytest.fixture(scope="module")
def readme():
    """The README's loop of one's own: outputs x, u, Dhat; inputs yd, dyd, d."""
    blocks = [
        nsvctl.affine_plant(1, _F, _G),
        nsvctl.saturation(1, LIMITS, inputs="v", outputs="u"),
        nsvctl.tsm_observer(1, _F, _G, GAINS.observer),
        nsvctl.auxiliary_system(1, _G, GAINS.auxiliary, limits=LIMITS),
        nsvctl.tsm_law(1, _F, _G, GAINS.law),
    ]
    loop = control.interconnect(
        blocks,
        inplist=["yd[0]", "dyd[0]", "d[0]"],
        outlist=["x[0]", "u[0]", "Dhat[0]"],
        inputs=["yd", "dyd", "d"],
        outputs=["x", "u", "Dhat"],
    )
    X0 = nsvctl.initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0})
    return nsvctl.simulate(loop, T, U, X0, method="euler")


@pytest.fixture(scope="module")
def tsm():
    loop = nsvctl.tsm_loop(1, _F, _G, GAINS, LIMITS)
    X0 = nsvctl.initial_state(loop, {"x[0]": 1.0, "z[0]": 1.0})
    return nsvctl.simulate(loop, T, U, X0, method="euler")


def _lines(ax, label):
    return [line for line in ax.get_lines() if line.get_label() == label]


def _matches(resp, line, values):
    """The line's points lie on ``values`` (a signal of ``resp``) at the line's times."""
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    k = np.searchsorted(resp.time, x)
    assert np.allclose(resp.time[k], x) and x.size > 10
    return np.allclose(y, values[k])


def test_tsm_loop_figure_has_every_row_with_the_response_data(tsm):
    fig = nsvctl.loop_figure(tsm, units={"x": "rad"})
    assert isinstance(fig, Figure)
    axes = fig.axes
    assert len(axes) == 5  # states, errors, inputs, sliding, D̂
    x, yd, u, v, s, dhat, d = nsvctl.signals(
        tsm, "x[0]", "yd[0]", "u[0]", "v[0]", "s[0]", "Dhat[0]", "d[0]"
    )
    assert _matches(tsm, _lines(axes[0], "state")[0], x)
    assert _matches(tsm, _lines(axes[0], "reference")[0], yd)
    assert axes[0].get_ylabel() == "x[0] (rad)"
    error = axes[1].get_lines()[0]
    assert axes[1].get_yscale() == "log" and _matches(tsm, error, np.abs(x - yd))
    assert _matches(tsm, _lines(axes[2], "applied input")[0], u)
    assert _matches(tsm, _lines(axes[2], "unsaturated command")[0], v)
    levels = sorted(
        line.get_ydata()[0] for line in axes[2].get_lines() if line.get_linestyle() == ":"
    )
    assert levels == [-1.0, 1.5]  # the saturation, found in the run's params
    low, high = axes[2].get_ylim()
    assert low < -1.0 and high > 1.5 and high - low < 2 * 2.5
    assert _matches(tsm, _lines(axes[3], "sliding variable")[0], s)
    assert _matches(tsm, _lines(axes[4], r"estimate $\hat D$")[0], dhat)
    assert _matches(tsm, _lines(axes[4], "disturbance")[0], d)
    assert "tsm_loop" in fig._suptitle.get_text()


def test_readme_loop_figure_finds_the_single_signal_names(readme):
    fig = nsvctl.loop_figure(readme)
    assert len(fig.axes) == 4  # no sliding variable is an output of this loop
    x, dhat = nsvctl.signals(readme, "x", "Dhat")
    assert _matches(readme, _lines(fig.axes[0], "state")[0], x)
    assert _matches(readme, _lines(fig.axes[3], r"estimate $\hat D$")[0], dhat)
    assert not _lines(fig.axes[2], "unsaturated command")


def test_limits_given_are_drawn_and_command_marked(tsm):
    tight = nsvctl.SaturationLimits(upper=0.05, lower=-0.05)
    fig = nsvctl.loop_figure(tsm, limits=tight, sliding=(), estimates=())
    inputs = fig.axes[2]
    assert len(fig.axes) == 3
    assert sorted(
        line.get_ydata()[0] for line in inputs.get_lines() if line.get_linestyle() == ":"
    ) == [-0.05, 0.05]
    # v leaves ±0.05·1.3: triangles on the edge and a note of its range
    assert any(line.get_marker() in ("^", "v") for line in inputs.get_lines())
    assert any("off scale" in t.get_text() for t in inputs.texts)


def test_a_missing_name_is_refused_naming_it_and_what_exists(tsm):
    with pytest.raises(
        ValueError,
        match=r"sliding: the response has no signal \['sigma\[0\]'\]"
        r".*it has: \['x\[0\]'",
    ):
        nsvctl.loop_figure(tsm, sliding=["sigma[0]"])
    with pytest.raises(ValueError, match="references=.*needs 1 names"):
        nsvctl.loop_figure(tsm, references=["yd[0]", "dyd[0]"])
    with pytest.raises(ValueError, match="pick one of a TimeResponseList"):
        nsvctl.loop_figure(control.TimeResponseList([tsm, tsm]))
    bare = control.TimeResponseData(T, np.zeros((1, T.size)), output_labels=["y"], issiso=False)
    with pytest.raises(ValueError, match="nothing to draw.*it has: \\['y'\\]"):
        nsvctl.loop_figure(bare)
