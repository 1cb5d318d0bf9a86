"""Figures: the user's matplotlib state is left alone, every figure returns a Figure
and draws into given axes, long series are decimated without losing their extremes."""

import pathlib
import re
import subprocess
import sys
import textwrap

import numpy as np

import nsvctl
import pytest
import control
from matplotlib.figure import Figure

from nsvctl.studies import figures, plotting
from nsvctl.studies.scenario import Scenario
from nsvctl.studies.study import run_scenario

ROOT = pathlib.Path(__file__).resolve().parents[1]

# Imports every nsvctl module and makes every figure of the package, then
# reports the backend, pyplot's open figures, the rcParams that changed and
# whether other global state (python-control, warnings, numpy) stayed the same.
_EVERY_FIGURE = textwrap.dedent("""
    import importlib, pkgutil, sys, tempfile, warnings
    import numpy, control, matplotlib
    before_backend = matplotlib.get_backend()
    before_rc = dict(matplotlib.rcParams)
    before_other = (dict(control.config.defaults), list(warnings.filters), numpy.geterr())
    import nsvctl, nsvctl.analysis
    for pkg in (nsvctl, nsvctl.analysis):
        for info in pkgutil.walk_packages(pkg.__path__, f"{pkg.__name__}."):
            if info.name != "nsvctl.__main__":
                importlib.import_module(info.name)
    from nsvctl.studies import figures
    from nsvctl.studies.scenario import Scenario
    from nsvctl.studies.study import run_scenario
    from nsvctl.analysis import bounds, compare, campaign_report
    out = tempfile.mkdtemp()
    result = run_scenario(Scenario(T=6.0))
    result.save(out, formats=("png", "pdf", "svg"))
    for make in figures.FIGURES.values():
        make(result.response)
    scenarios = compare.comparison_scenarios(T=0.3)
    comparison = compare.compare({"nominal": scenarios["nominal"]}, t_skip=0.1)
    compare.save_comparison(comparison, out)
    response = bounds.simulate_observer_transient(Scenario(T=0.3))
    bounds.check_cascade(response).plot(f"{out}/bounds.png")
    rows = [{"index": i, "finite": True, "passed": i % 2 == 0, "param_eps_F": 0.01 * i,
             "alpha_max_deg": 0.1 * i, "beta_max_deg": 0.1, "mu_max_deg": 0.2,
             "m_ctrl_sat_fraction": 0.1} for i in range(8)]
    campaign_report.campaign_figures(rows, out, "c")
    import matplotlib.pyplot as plt
    changed = sorted(k for k, v in matplotlib.rcParams.items()
                     if str(v) != str(before_rc.get(k)))
    same = before_other == (dict(control.config.defaults), list(warnings.filters),
                            numpy.geterr())
    print(before_backend, matplotlib.get_backend(), len(plt.get_fignums()), changed, same,
          sep="|")
""")


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["pdf", "svg"])
def test_importing_and_plotting_leave_the_backend_and_pyplot_alone(backend):
    env = {**__import__("os").environ, "MPLBACKEND": backend}
    out = (
        subprocess.run(
            [sys.executable, "-c", _EVERY_FIGURE],
            capture_output=True,
            text=True,
            env=env,
            cwd=ROOT,
            check=True,
        )
        .stdout.strip()
        .splitlines()[-1]
    )
    before, after, open_figures, changed, same = out.split("|")
    assert before == after == backend
    assert open_figures == "0"  # nothing went through pyplot
    assert changed == "[]"  # matplotlib.rcParams
    assert same == "True"  # python-control's defaults, warning filters, numpy error state


@pytest.fixture(scope="module")
def result():
    return run_scenario(Scenario(T=6.0))


def _letters(fig):
    return [
        t.get_text()
        for ax in fig.axes
        for t in ax.texts
        if re.fullmatch(r"\([a-z]\)", t.get_text())
    ]


def _line(ax, label):
    (line,) = [ln for ln in ax.lines if ln.get_label() == label]
    return line


@pytest.mark.parametrize(
    "make, shape",
    [
        (figures.attitude_figure, (4, 2)),
        (figures.moment_figure, (3, 1)),
        (figures.disturbance_figure, (3, 4)),
    ],
)
def test_figures_return_figures_and_draw_into_given_axes(result, make, shape):
    fig = make(result)
    assert isinstance(fig, Figure) and len(fig.axes) == shape[0] * shape[1]
    assert _letters(fig) == [f"({c})" for c in "abcdefghijkl"[: len(fig.axes)]]
    host = Figure()
    axes = host.subplots(*shape)
    assert make(result.response, ax=axes) is host
    assert all(ax.lines for ax in axes.reshape(-1))


def test_moment_figure_is_in_MNm_with_the_unsaturated_command_dashed(result):
    fig = figures.moment_figure(result)
    ax = fig.axes[0]
    assert "MN·m" in ax.get_ylabel() and "N·m)" not in ax.get_ylabel().replace("MN·m", "")
    dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    solid = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
    assert len(dashed) == 1 and len(solid) == 1
    v_M = result.signal("v_M[0]") / 1e6
    assert np.max(dashed[0].get_ydata()) == pytest.approx(v_M.max())  # extremes kept
    assert ax.get_yaxis().get_offset_text().get_text() == ""


def test_disturbance_figure_needs_the_true_disturbance(result):
    without = nsvctl.select(
        result.response, *[n for n in result.response.output_labels if not n.startswith("D_")]
    )
    with pytest.raises(ValueError, match=r"no signal \['D_s\[0\]'"):
        figures.disturbance_figure(without)
    fig = figures.disturbance_figure(result.response)
    true = _line(fig.axes[0], "true $D$").get_ydata()
    assert np.max(true) == pytest.approx(np.degrees(result.signal("D_s[0]")).max())


@pytest.mark.slow
def test_every_figure_displays_in_jupyter_without_pyplot(result):
    # IPython's own PNG formatter, as a kernel runs it before pyplot has made a figure
    # (no printer registered for Figure): it falls back to the object's _repr_png_.
    from IPython.core.formatters import PNGFormatter

    png = PNGFormatter()
    for make in (figures.attitude_figure, figures.moment_figure, figures.disturbance_figure):
        data = png(make(result))
        assert isinstance(data, bytes) and data.startswith(b"\x89PNG")


def test_written_pngs_have_the_resolution_of_a_paper(result, tmp_path):
    from PIL import Image

    paths = figures.save_figures(result, str(tmp_path))
    for path in paths:
        with Image.open(path) as image:
            assert image.info["dpi"] == pytest.approx((150, 150), abs=0.1)  # stored per metre
    assert plotting.DPI >= 150


def test_attitude_figure_has_an_error_panel_per_column(result):
    """|response − command| of each channel on a log axis (a zero error is left out)."""
    fig = figures.attitude_figure(result)
    axes = np.array(fig.axes).reshape(4, 2)
    for ax, first in zip(axes[3], ("alpha", "p")):
        assert ax.get_yscale() == "log"
        assert ax.get_ylabel().startswith("|error|")
        assert len([ln for ln in ax.lines if ln.get_label().endswith("error|")]) == 3
    error = _line(axes[3, 0], r"|$\alpha$ error|").get_ydata()
    expected = np.abs(np.degrees(result.signal("alpha") - result.signal("alpha_d")))
    assert np.max(error) == pytest.approx(expected.max())
    assert np.min(error) >= 0


def test_a_result_s_figures_are_titled_by_what_they_show_and_the_run(result):
    title = figures.attitude_figure(result)._suptitle.get_text()
    assert title.startswith("Attitude and rates against their commands")
    assert f"{result.gains} gains" in title and "/" not in title.replace("°/s", "")


def test_moment_figure_marks_where_the_command_leaves_the_axis(result):
    fig = figures.moment_figure(result)
    v_M = result.signal("v_M[1]") / 1e6
    ax = fig.axes[1]
    low, high = ax.get_ylim()
    assert v_M.max() > high or v_M.min() < low  # the transient saturates m
    notes = [t.get_text() for t in ax.texts if "off scale" in t.get_text()]
    assert notes == [f"command off scale: {v_M.min():.3g} to {v_M.max():.3g} MN·m"]
    marks = [ln for ln in ax.lines if ln.get_marker() in ("^", "v")]
    assert marks and all(set(ln.get_ydata()) <= {low, high} for ln in marks)
    inside = [
        a
        for a, i in zip(fig.axes, range(3))
        if low <= (result.signal(f"v_M[{i}]") / 1e6).min()
        and (result.signal(f"v_M[{i}]") / 1e6).max() <= a.get_ylim()[1]
    ]
    for a in inside:
        assert not [t for t in a.texts if "off scale" in t.get_text()]


@pytest.fixture(scope="module")
def paper_result():
    return run_scenario(Scenario(T=3.0), gains="paper", t_skip=1.0)


def test_disturbance_figure_shows_the_error_and_the_true_D_of_the_paper_gains(paper_result):
    fig = figures.disturbance_figure(paper_result)
    axes = np.array(fig.axes).reshape(3, 4)
    true = np.degrees(paper_result.signal("D_s[0]"))
    raw = np.degrees(paper_result.signal("Dhat_raw_s[0]"))
    low, high = axes[0, 0].get_ylim()
    assert np.ptp(raw) > 10 * np.ptp(true)  # the raw estimate of the paper's gains chatters
    assert true.min() >= low and true.max() <= high and high - low <= 1.5 * np.ptp(true)
    assert [t.get_text() for t in axes[0, 0].texts if "raw" in t.get_text()] == [
        f"raw estimate off scale: {raw.min():.3g} to {raw.max():.3g} °/s"
    ]
    for ax in axes[:, [1, 3]].reshape(-1):
        assert ax.get_yscale() == "log" and ax.get_ylabel().startswith(r"$|D - \hat D|$")
        labels = {ln.get_label() for ln in ax.lines}
        assert {r"raw $\hat D$", r"filtered $\hat D$"} <= labels
    error = _line(axes[0, 1], r"filtered $\hat D$").get_ydata()
    filtered = np.degrees(paper_result.signal("Dhat_s[0]"))
    assert np.max(error) == pytest.approx(np.abs(true - filtered).max())


def test_recycled_figures_come_out_as_new_ones_pixel_for_pixel(result, paper_result, tmp_path):
    import matplotlib.image

    new = figures.save_figures(result, str(tmp_path / "new"))
    with plotting.recycled_figures():
        # another run first: other limits, log decades, clipping notes and length
        figures.save_figures(paper_result, str(tmp_path / "other"))
        first = figures.attitude_figure(paper_result)
        recycled = figures.save_figures(result, str(tmp_path / "recycled"))
        assert figures.attitude_figure(result) is first
    assert figures.attitude_figure(result) is not first  # outside the block: new ones
    assert len(new) == len(recycled) == 3
    for a, b in zip(new, recycled):
        assert np.array_equal(matplotlib.image.imread(a), matplotlib.image.imread(b)), b


def _pixels(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()).copy()


def test_ticks_placed_once_per_draw_give_matplotlib_s_pixels(paper_result):
    from matplotlib.axis import XAxis, YAxis

    fig = figures.disturbance_figure(paper_result)  # log and linear axes, shared x
    kinds = {type(axis) for ax in fig.axes for axis in (ax.xaxis, ax.yaxis)}
    assert kinds == {plotting._XAxis, plotting._YAxis}
    ours = _pixels(fig)
    for ax in fig.axes:  # the same figure on matplotlib's own axes
        ax.xaxis.__class__, ax.yaxis.__class__ = XAxis, YAxis
    assert np.array_equal(_pixels(fig), ours)
    plotting._ticks_once_per_draw(fig.axes[0])  # back; then a draw after other limits
    fig.axes[0].set_ylim(-100.0, 100.0)  # placed anew, not the last draw's ticks
    changed = _pixels(fig)
    fig.axes[0].xaxis.__class__, fig.axes[0].yaxis.__class__ = XAxis, YAxis
    assert np.array_equal(_pixels(fig), changed) and not np.array_equal(changed, ours)
    assert not hasattr(fig.axes[0].yaxis, "_nsvctl_drawing")  # nothing kept after a draw


def test_envelope_keeps_every_extreme_per_column():
    rng = np.random.default_rng(1)
    t = np.arange(100_001) * 1e-3
    data = np.vstack([np.sin(t) + 0.3 * rng.standard_normal(t.size), np.sign(np.sin(50 * t))])
    keep = plotting.envelope_indices(t, data, 500)
    assert keep.size <= 2 * 2 * 500 + 2 and keep[0] == 0 and keep[-1] == t.size - 1
    assert np.all(np.diff(keep) > 0)
    size = -(-t.size // 500)  # the equal runs of samples, one per column
    for row in data:
        for start in range(0, t.size, size):
            run = slice(start, start + size)
            inside = keep[(keep >= start) & (keep < start + size)]
            assert row[inside].max() == row[run].max() and row[inside].min() == row[run].min()
    assert np.array_equal(plotting.envelope_indices(t[:10], data[:, :10], 500), np.arange(10))
    with pytest.raises(ValueError, match="columns"):
        plotting.envelope_indices(t, data, 0)


def test_a_saved_png_holds_the_pixels_matplotlib_draws_and_its_resolution(result, tmp_path):
    import matplotlib.image
    from PIL import Image

    fig = figures.moment_figure(result)
    (path,) = plotting.save_figure(fig, str(tmp_path / "ours"), ("png",), dpi=150)
    fig.savefig(tmp_path / "matplotlib.png", dpi=150)  # Pillow's encoder
    ours, theirs = (matplotlib.image.imread(p) for p in (path, tmp_path / "matplotlib.png"))
    assert ours.shape == theirs.shape == (round(5.6 * 150), 7 * 150, 4)
    assert np.array_equal(ours, theirs)
    with Image.open(path) as image, Image.open(tmp_path / "matplotlib.png") as reference:
        assert image.info["dpi"] == reference.info["dpi"] == pytest.approx((150, 150), rel=1e-4)
        assert image.info["Software"] == reference.info["Software"]
    rng = np.random.default_rng(2)
    every_byte = np.stack([rng.permutation(256) for _ in range(4)], -1).astype(np.uint8)
    for rgba in (every_byte.reshape(16, 16, 4), np.zeros((1, 3, 4), np.uint8)):  # and one row
        (tmp_path / "noise.png").write_bytes(plotting.png_bytes(rgba, 72))
        with Image.open(tmp_path / "noise.png") as image:
            assert image.mode == "RGBA" and np.array_equal(np.asarray(image), rgba)
    with pytest.raises(ValueError, match="rgba"):
        plotting.png_bytes(np.zeros((2, 2, 3), np.uint8), 72)


def test_save_figure_rejects_unknown_formats(tmp_path):
    with pytest.raises(ValueError, match="formats"):
        plotting.save_figure(Figure(), str(tmp_path / "x"), ("png", "jpeg"))
    with pytest.raises(ValueError, match="formats"):
        plotting.save_figure(Figure(), str(tmp_path / "x"), "png")


def test_any_time_response_with_the_signals_works(result):
    r = nsvctl.select(
        result.response, *[n for n in result.response.output_labels if not n.endswith("_d")]
    )  # no commands
    renamed = control.TimeResponseData(r.time, r.y, output_labels=r.output_labels, issiso=False)
    with pytest.raises(ValueError, match="alpha_d"):
        figures.attitude_figure(renamed)
    assert isinstance(figures.moment_figure(renamed), Figure)


def test_plot_signals_draws_on_a_subfigure_each_column_once():
    """A response's signals drawn into the axes of a matplotlib subfigure (a figure composed
    of panels): decimated to the width of those axes, as on a figure of its own."""
    t = np.linspace(0.0, 10.0, 20001)
    response = control.TimeResponseData(
        t,
        np.sin(50 * t)[None, :],
        inputs=np.zeros((1, t.size)),
        output_labels=["y"],
        input_labels=["u"],
    )
    fig = Figure(figsize=(8, 3), dpi=100)
    left, right = fig.subfigures(1, 2)
    axes = np.array([[left.subplots()]])
    plotting.plot_signals(axes, response, ["y"])
    (line,) = axes[0, 0].get_lines()
    columns = axes[0, 0].bbox.width
    assert 100 < columns < 400  # half the figure's 800 pixels, less the margins
    assert len(line.get_xdata()) <= 4 * columns + 4 < t.size
    assert np.max(line.get_ydata()) == np.max(np.sin(50 * t))  # the extremes kept
