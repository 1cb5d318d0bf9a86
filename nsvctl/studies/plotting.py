"""Plotting helpers shared by every nsvctl figure, without touching pyplot's state.

Figures are `matplotlib.figure.Figure` objects made directly (not through
`matplotlib.pyplot`), so making and saving them neither opens windows, nor
changes the current figure, nor needs a backend switch: the user's backend,
inline plotting in Jupyter and interactive sessions stay as they were.  A
caller who wants the figure in its own layout passes ``ax``.

Long series are drawn through :func:`envelope_indices`: per pixel column the
samples with the smallest and largest value are kept, so a 30 001-sample run
draws about two points per column and chattering stays visible as a band.

A loop that draws and saves figures of the same layouts many times (``nsvctl
paper``: three figures per configuration) does so inside
:func:`recycled_figures`: each layout's figure, its axes, their tick artists
and its renderer with the renderer's cache of text layouts are made once and
emptied for the next figure, which comes out pixel for pixel as a new one.

PNGs are written by :func:`png_bytes` from the pixels matplotlib draws (in
about a third of the time Pillow's encoder takes).
"""

import contextlib
import contextvars
import io
import os
import struct
import zlib

import numpy as np
import control
import matplotlib
from matplotlib.axis import XAxis, YAxis
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..files.outputs import naming_path
from ..engine.signals import signals
from .choices import FORMATS  # re-exported: the CLI reads it there

__all__ = [
    "OKABE_ITO",
    "COLORS",
    "FORMATS",
    "DPI",
    "MARGINS",
    "InlineFigure",
    "figure_axes",
    "recycled_figures",
    "label_panels",
    "symlog_axis",
    "mark_clipping",
    "envelope_indices",
    "plot_signals",
    "check_formats",
    "save_figure",
    "png_bytes",
]

OKABE_ITO = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky blue": "#56B4E9",
    "bluish green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish purple": "#CC79A7",
}
"""The Okabe–Ito colour-blind-safe palette."""
COLORS = tuple(
    OKABE_ITO[c]
    for c in (
        "blue",
        "orange",
        "bluish green",
        "reddish purple",
        "vermillion",
        "sky blue",
        "black",
        "yellow",
    )
)
"""Line colours in order of use (Okabe–Ito, the low-contrast yellow last). The first three
(blue, orange, bluish green) are the three controllers of a comparison: orange rather than
vermillion, which protanopes confuse with the bluish green."""
DPI = 150
"""Resolution (dots per inch) of every PNG nsvctl writes or displays."""


MARGINS = dict(left=0.08, right=0.985, bottom=0.13, top=0.95, hspace=0.32, wspace=0.2)
"""Margins of a new figure (fractions of its size), room for a legend below the panels."""


class InlineFigure(Figure):
    """A `matplotlib.figure.Figure` that displays itself in Jupyter.

    nsvctl makes its figures without pyplot, so IPython's inline backend,
    which registers its PNG printer for `Figure` only once pyplot has made a
    figure, may not know them yet; IPython then falls back to the object's
    ``_repr_png_``, defined here.  Once the inline backend is active its own
    printer takes precedence (the figure still shows once): pyplot shows
    only the figures it manages, and these are not.
    """

    def _repr_png_(self):
        """The figure as PNG bytes at :data:`DPI` (what IPython displays)."""
        buffer = io.BytesIO()
        self.savefig(buffer, format="png", dpi=DPI)
        return buffer.getvalue()


def figure_axes(ax=None, shape=(1, 1), figsize=None, margins=None, **subplots):
    """The figure and a 2-D array of axes to draw on.

    Parameters
    ----------
    ax : matplotlib.axes.Axes or array_like of Axes, optional
        Draw here (``prod(shape)`` axes, any nesting); default a new
        `matplotlib.figure.Figure` with ``fig.subplots(*shape, **subplots)``.
    shape : tuple of int
        Rows, columns.
    figsize : tuple of float, optional
        Size (in) of a new figure (an :class:`InlineFigure`).
    margins : dict, optional
        `Figure.subplots_adjust` keywords of a new figure, default
        :data:`MARGINS` (fixed margins: a layout engine would double the
        time to save).
    **subplots
        Passed to `Figure.subplots` for a new figure (e.g. ``sharex=True``).

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : ndarray of Axes, shape ``shape``

    Raises
    ------
    ValueError
        If ``ax`` does not hold ``prod(shape)`` axes.

    Notes
    -----
    Inside :func:`recycled_figures` a new figure of a layout (``shape``,
    ``figsize``, ``margins``, ``subplots``) made there before is that figure
    again, emptied by :func:`_empty`.
    """
    if ax is None:
        recycled = _RECYCLED.get()
        key = (
            shape,
            figsize,
            tuple(sorted({**MARGINS, **(margins or {})}.items())),
            tuple(sorted(subplots.items())),
        )
        if recycled is not None and key in recycled:
            fig, axes = recycled[key]
            _empty(fig)
            return fig, axes
        fig = InlineFigure(figsize=figsize)
        fig.subplots_adjust(**{**MARGINS, **(margins or {})})
        axes = fig.subplots(*shape, squeeze=False, **subplots)
        for each in axes.reshape(-1):
            _ticks_once_per_draw(each)
        if recycled is not None:
            FigureCanvasAgg(fig)  # kept with its renderer between savefig calls
            recycled[key] = fig, axes
        return fig, axes
    axes = np.asarray(ax, dtype=object).reshape(-1)
    if axes.size != int(np.prod(shape)):
        raise ValueError(f"ax: needs {int(np.prod(shape))} axes (shape {shape}), got {axes.size}")
    return axes[0].figure, axes.reshape(shape)


class _TicksOncePerDraw:
    """Mixed into the x and y axes of nsvctl's own figures (:func:`figure_axes`): one
    placement of the ticks and one measure of their labels per draw of an axis.

    matplotlib's `matplotlib.axis.Axis.draw` places the ticks and measures their
    labels (its ``_update_ticks`` and ``_get_ticklabel_bboxes``) for the ticks, then
    again to place the axis label beside them; nothing they depend on changes in
    between, so the first answers are kept until the draw ends (5.8 % fewer
    instructions for ``nsvctl paper``'s twelve figures).  Outside its own draw an axis
    computes them as before.
    """

    def draw(self, renderer, *args, **kwargs):
        self._nsvctl_drawing = {}
        try:
            return super().draw(renderer, *args, **kwargs)
        finally:
            del self._nsvctl_drawing

    def _update_ticks(self):
        kept = getattr(self, "_nsvctl_drawing", None)
        if kept is None:
            return super()._update_ticks()
        if "ticks" not in kept:
            kept["ticks"] = super()._update_ticks()
        return kept["ticks"]

    def _get_ticklabel_bboxes(self, ticks, renderer):
        kept = getattr(self, "_nsvctl_drawing", None)
        if kept is None or ticks is not kept.get("ticks"):
            return super()._get_ticklabel_bboxes(ticks, renderer)
        if kept.get("renderer") is not renderer:
            kept["renderer"] = renderer
            kept["boxes"] = super()._get_ticklabel_bboxes(ticks, renderer)
        return kept["boxes"]


class _XAxis(_TicksOncePerDraw, XAxis):
    """matplotlib's `matplotlib.axis.XAxis` with :class:`_TicksOncePerDraw`."""


class _YAxis(_TicksOncePerDraw, YAxis):
    """matplotlib's `matplotlib.axis.YAxis` with :class:`_TicksOncePerDraw`."""


_ONCE_PER_DRAW = {XAxis: _XAxis, YAxis: _YAxis}


def _ticks_once_per_draw(ax):
    """Give the x and y axes of ``ax`` :class:`_TicksOncePerDraw` (those of other kinds,
    e.g. polar, stay as they are)."""
    for axis in (ax.xaxis, ax.yaxis):
        kind = _ONCE_PER_DRAW.get(type(axis))
        if kind is not None:
            axis.__class__ = kind


_RECYCLED = contextvars.ContextVar("nsvctl_recycled_figures", default=None)


@contextlib.contextmanager
def recycled_figures():
    """Draw each figure layout made inside on one figure, emptied before each reuse.

    For loops that make, save and drop figures of the same layouts, such as
    :func:`nsvctl.studies.paper.run_paper` (three figures per configuration):
    a new figure of a layout made before in the block (:func:`figure_axes`
    without ``ax``) is that figure again, its data, texts and legends removed
    and its scales and limits reset.  The axes and their tick artists are not
    made again, and the figure keeps its Agg canvas, whose renderer caches the
    layout of every text (tick labels, mathtext) it has drawn.  A saved PNG
    is the same pixel for pixel as that of a new figure.

    A figure made inside is valid until the next figure of its layout is
    made inside: keep none of them past that.  Nested blocks share nothing.

    Yields
    ------
    None
        The block runs with recycling on; it is off again on leaving it.

    Examples
    --------
    >>> from nsvctl.studies.plotting import figure_axes, recycled_figures
    >>> with recycled_figures():
    ...     first, _ = figure_axes(shape=(2, 1))
    ...     second, _ = figure_axes(shape=(2, 1))
    >>> first is second
    True
    """
    token = _RECYCLED.set({})
    try:
        yield
    finally:
        _RECYCLED.reset(token)


def _empty(fig):
    """Bring a figure of :func:`figure_axes` back to its state when new: its axes visible,
    without data, texts, legends or labels, on linear scales autoscaled to nothing."""
    for ax in fig.axes:
        for artist in [
            *ax.lines,
            *ax.texts,
            *ax.collections,
            *ax.patches,
            *ax.images,
            *ax.artists,
            *ax.tables,
        ]:
            artist.remove()
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        for loc in ("left", "center", "right"):
            if ax.get_title(loc):
                ax.set_title("", loc=loc)
        ax.set_xlabel("")
        ax.set_ylabel("")
        for axis, set_scale in ((ax.xaxis, ax.set_xscale), (ax.yaxis, ax.set_yscale)):
            if not _as_new(axis):  # a scale set on shared axes is set on each: n² calls
                set_scale("linear")
        ax.relim()
        ax.set_autoscale_on(True)
        ax.set_visible(True)
    for legend in list(fig.legends):
        legend.remove()
    if fig.get_suptitle():
        fig.suptitle("")
    # control.time_response_plot keeps its colour cycle's position on the figure
    for name in ("_output_offset", "_input_offset"):
        vars(fig).pop(name, None)


def _as_new(axis):
    """Whether ``axis`` is on a linear scale with its default tick locators and formats."""
    return axis.get_scale() == "linear" and all(
        getattr(axis, f"isDefault_{part}") for part in ("majloc", "minloc", "majfmt", "minfmt")
    )


def label_panels(axes):
    """Letter the panels (a), (b), ... row by row, just above each top-left corner.

    (Text, not axes titles: titles make matplotlib measure every tick label
    to place them, which doubles the time to save a figure.)

    Parameters
    ----------
    axes : matplotlib.axes.Axes or array of them
        The panels, in reading order.
    """
    for k, ax in enumerate(np.asarray(axes, dtype=object).reshape(-1)):
        ax.text(
            0.0,
            1.015,
            f"({chr(ord('a') + k)})",
            transform=ax.transAxes,
            ha="left",
            va="bottom",
            fontweight="bold",
            fontsize=9,
        )


def symlog_axis(ax, linthresh, label):
    """A symmetric-log y axis whose linear range is stated in its label.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    linthresh : float
        Half-width of the linear range (> 0), in the axis' units.
    label : str
        The axis label.  The scale is stated above the panel's upper right
        corner: ``symlog: linear within ±linthresh``.
    """
    ax.set_yscale("symlog", linthresh=linthresh)
    ax.set_ylabel(label)
    ax.text(
        1.0,
        1.015,
        f"symlog: linear within ±{linthresh:g}",
        transform=ax.transAxes,
        ha="right",
        va="bottom",
        fontsize=7,
    )


_CLIPPING_NOTE = "nsvctl-clipping-note"


def mark_clipping(ax, time, values, name, unit, color):
    """Mark where a series leaves the vertical range of its axes.

    Triangles on the upper (lower) edge of the panel at the times the series
    is above (below) it, and a note of its true range in the upper left
    corner (below the notes of series marked before).  Call it after the
    axes' limits are set.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    time, values : array_like, shape (N,)
        The series, in the axes' units.
    name, unit : str
        For the note, e.g. ``"command"`` and ``"MN·m"``: plain text, since the numbers make
        each note a new string, which matplotlib would parse again for every figure if it
        held mathtext (and which would push the figures' labels out of its cache).
    color : str
        Colour of the marks (that of the series).

    Returns
    -------
    bool
        Whether the series left the range (and was marked).
    """
    time, values = np.asarray(time, dtype=float), np.asarray(values, dtype=float)
    low, high = ax.get_ylim()
    edges = np.linspace(time[0], time[-1], 61)  # at most one mark per 1/60 of the run
    marked = False
    for outside, edge, marker in ((values > high, high, "^"), (values < low, low, "v")):
        if outside.any():
            bins = np.unique(np.clip(np.searchsorted(edges, time[outside]) - 1, 0, 59))
            centres = 0.5 * (edges[bins] + edges[bins + 1])
            ax.plot(
                centres,
                np.full(centres.size, edge),
                marker,
                color=color,
                ms=4,
                linestyle="none",
                clip_on=False,
            )
            marked = True
    if marked:
        finite = values[np.isfinite(values)]
        notes = sum(t.get_gid() == _CLIPPING_NOTE for t in ax.texts)
        ax.text(
            0.01,
            0.96 - 0.11 * notes,
            f"{name} off scale: {finite.min():.3g} to {finite.max():.3g} {unit}",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=7,
            color=color,
            bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=1),
            gid=_CLIPPING_NOTE,
        )
    return marked


def envelope_indices(time, data, columns):
    """Indices of the samples that draw ``data`` at ``columns`` pixel columns.

    The samples are split into ``columns`` equal runs; in each run the
    indices of the smallest and largest value of every row are kept, with the
    first and last sample.  Drawn through these indices a line looks the same
    as through all samples at that width (each column spans the same values).

    Parameters
    ----------
    time : array_like, shape (N,)
    data : array_like, shape (rows, N) or (N,)
    columns : int
        Pixel columns (> 0).

    Returns
    -------
    ndarray of int
        Sorted, unique; all of ``range(N)`` when N <= 2 * columns.
    """
    n = np.asarray(time).size
    if columns < 1:
        raise ValueError(f"columns={columns!r}: must be >= 1")
    if n <= 2 * columns:
        return np.arange(n)
    data = np.atleast_2d(np.asarray(data, dtype=float))
    run = -(-n // columns)
    padded = np.pad(data, ((0, 0), (0, run * columns - n)), mode="edge")
    blocks = np.where(np.isfinite(padded), padded, 0.0).reshape(data.shape[0], columns, run)
    start = np.arange(columns) * run
    kept = np.zeros(n, dtype=bool)  # sorted and unique without sorting
    for k in (start + blocks.argmin(axis=2), start + blocks.argmax(axis=2), [0, n - 1]):
        kept[np.minimum(np.ravel(k), n - 1)] = True
    return np.flatnonzero(kept)


def _columns(ax):
    """The pixel columns ``ax`` spans, on a figure or on a subfigure of one."""
    return max(1, int(ax.bbox.width))


def plot_signals(axes, response, names, *, scale=1.0, **line):
    """Draw named signals of a response, one per axes, with `control.time_response_plot`.

    The signals are decimated by :func:`envelope_indices` to the width of the
    axes first.

    Parameters
    ----------
    axes : array_like of matplotlib.axes.Axes
        One axes per name.
    response : control.TimeResponseData
        Any response carrying the names (outputs, inputs or states).
    names : sequence of str
    scale : float
        Factor applied to the values (e.g. rad to deg).
    **line
        Line properties (``color``, ``linestyle``, ``linewidth``, ``label``, ...; the full names, as `control.time_response_plot` sets its own ``linestyle``).

    Returns
    -------
    control.ControlPlot
    """
    axes = np.asarray(axes, dtype=object).reshape(-1, 1)
    data = signals(response, *names) * scale
    keep = envelope_indices(response.time, data, _columns(axes[0, 0]))
    sub = control.TimeResponseData(
        np.asarray(response.time)[keep], data[:, keep], output_labels=list(names), issiso=False
    )
    return control.time_response_plot(sub, ax=axes, plot_inputs=False, show_legend=False, **line)


def _chunk(kind, data):
    """One PNG chunk: length, type, data and CRC."""
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_bytes(rgba, dpi):
    """A PNG file of an 8-bit RGBA image, written for speed.

    Every row but the first is stored as its difference to the row above
    (PNG's "Up" filter, one numpy subtraction) and compressed at zlib level 1;
    Pillow, which matplotlib uses, tries all five filters on every row, and
    takes about three times as long for files of the same size.  The file says
    its resolution (``pHYs``) and the software, as matplotlib's PNGs do.

    Parameters
    ----------
    rgba : array_like of uint8, shape (height, width, 4)
        The pixels, top row first.
    dpi : float
        Resolution recorded in the file.

    Returns
    -------
    bytes
    """
    rgba = np.ascontiguousarray(rgba, dtype=np.uint8)
    if rgba.ndim != 3 or rgba.shape[2] != 4:
        raise ValueError(f"rgba: must have shape (height, width, 4), got {rgba.shape}")
    height, width = rgba.shape[:2]
    rows = rgba.reshape(height, width * 4)
    filtered = np.empty((height, width * 4 + 1), dtype=np.uint8)
    filtered[:, 0] = 2  # Up
    filtered[0, 0] = 0  # the first row: no row above
    filtered[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filtered[1:, 1:])  # modulo 256
    per_metre = int(dpi / 0.0254 + 0.5)
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/"
    return b"".join(
        [
            b"\x89PNG\r\n\x1a\n",
            _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)),
            _chunk(b"tEXt", b"Software\0" + software.encode("latin-1")),
            _chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)),
            _chunk(b"IDAT", zlib.compress(filtered.tobytes(), 1)),
            _chunk(b"IEND", b""),
        ]
    )


def _write_png(fig, path, dpi):
    """Save ``fig`` as a PNG through :func:`png_bytes` (matplotlib draws the pixels)."""
    raw = io.BytesIO()
    fig.savefig(raw, format="rgba", dpi=dpi)
    width, height = (int(v) for v in fig.get_size_inches() * dpi)
    if raw.tell() != width * height * 4:  # cropped (savefig.bbox = "tight"): matplotlib's PNG
        fig.savefig(path, dpi=dpi)
        return
    pixels = np.frombuffer(raw.getbuffer(), dtype=np.uint8).reshape(height, width, 4)
    with open(path, "wb") as fh:
        fh.write(png_bytes(pixels, dpi))


def check_formats(formats):
    """Raise `ValueError` unless ``formats`` is a non-empty sequence of :data:`FORMATS`.

    Parameters
    ----------
    formats : sequence of str
        The formats asked for.
    """
    if isinstance(formats, str) or not formats or any(f not in FORMATS for f in formats):
        raise ValueError(f"formats={formats!r}: must be a sequence of one or more of {FORMATS}")


def save_figure(fig, stem, formats=("png",), dpi=DPI):
    """Write a figure as ``stem.<format>`` for each format; returns the paths.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    stem : str
        Path without extension.
    formats : sequence of {"png", "pdf", "svg"}
    dpi : int
        Resolution of the PNG.

    Returns
    -------
    list of str
        The paths written, one per format.
    """
    check_formats(formats)
    folder = os.path.dirname(stem)
    if folder:
        os.makedirs(folder, exist_ok=True)
    paths = []
    for fmt in formats:
        paths.append(f"{stem}.{fmt}")
        with naming_path(paths[-1]):
            if fmt == "png":
                _write_png(fig, paths[-1], dpi)
            else:
                fig.savefig(paths[-1], dpi=dpi)
    return paths
