"""Finite-time bounds of Lemma 1 checked against simulation.

The constants (α, λ, γ) of each block come from :mod:`nsvctl.analysis.lemma1` (the
paper's proofs derived again); this module takes a simulation, measures each
block's Lyapunov function per channel, and compares it with the bound.

Contents:

* :class:`LoopSignals`, :func:`cascade_signals`, :func:`tsm_loop_signals`:
  what a check needs from a simulation (σ, ξ, s, the true D, Δu, G(x), and the
  term by which ṡ departs from (23)).
* :func:`check_bounds`, :func:`check_cascade`, :class:`BoundsReport`: per block
  and channel V(t0), the bound, the measured settling time, whether the
  assumptions held; a table and a log-scale plot of V(t) against the envelope.
* :func:`simulate_observer_transient`: the study of the §5 scenario with the
  observers started off their surface that ``nsvctl bounds``
  (:mod:`nsvctl.analysis.bounds_cli`) checks.

Measuring on a fixed-step run
-----------------------------
With exact sign() the continuous-time solution reaches x_i = 0 and stays.  On
the Euler grid, x(t_{k+1}) = x(t_k) + dt ẋ(t_k): the variable crosses zero and
chatters with |x_i| ≤ dt|ẋ_i| (one step across the surface), and the sampled
inputs (zero-order hold, y_d(t_{k+1}) - y_d(t_k) ≠ dt ẏ_d(t_k)) leave an O(dt)
residual in ẋ that holds a continuous variable such as s a little off zero
without crossing it.  The *band* of a variable is the largest one-step change
after t0, ``h_i = max_{k ≥ k0} |x_i(t_{k+1}) - x_i(t_k)|`` = dt·max|ẋ_i|:
proportional to the step, and above both effects (conservatively: the largest
rate is usually the initial one).  V_i's band is ``h_i²/2`` (sums of these for
a vector or a whole loop).  The *measured settling time* is the first sample
after which V stays in its band to the end of the run.

The bound is checked along the whole run, not only at its end: for a V that
satisfies (4) from t0, the bound recomputed at any later sample,
t_k + T(V(t_k)) with T the time to zero of :func:`settling_time`, can never
end after t_s = t0 + T(V(t0)).  The report's *lag* is
``max_k [t_k + T(V(t_k))] - t_s`` over the samples outside the band (0 when
V stays under the envelope); a lag above one step dt is a violation.
"""

from dataclasses import dataclass
import math

import numpy as np

from nsvctl.blocks.paper import signal_names
from nsvctl.vehicles.cascade import ATTITUDE, RATES
from nsvctl.blocks.params import CascadeOptions, LoopGains, cascade_gains
from nsvctl.vehicles.nsv import MOMENT_NAMES, Vehicle, fast_gain, slow_gain
from nsvctl.blocks.paper import model_function
from nsvctl.studies.scenario import Scenario, disturbance_signals
from nsvctl.engine.signals import signals
from nsvctl.studies.plotting import COLORS, DPI, figure_axes, label_panels
from nsvctl.studies.study import (
    ENGINES,
    MEMORY_LIMIT_BYTES,
    ScenarioResult,
    check_results_memory,
    scenario_system,
    simulate_cascade,
)
from nsvctl.validate import check_finite

from .choices import SIGMA0_DEG  # re-exported: the CLI reads it there
from .lemma1 import loop_constants

__all__ = [
    "LoopSignals",
    "cascade_signals",
    "tsm_loop_signals",
    "check_bounds",
    "check_cascade",
    "BoundsReport",
    "simulate_observer_transient",
    "SIGMA0_DEG",
    "ENGINES",
]


# ---------------------------------------------------------------------------
# Signals of a run
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class LoopSignals:
    """What :func:`check_bounds` needs from one TSM loop along a run (SI units).

    Arrays are (n, N) over the N samples of ``time`` unless stated.

    Attributes
    ----------
    name : str
        Loop name in the report (``"slow"``, ``"fast"``, ``"generic"``).
    gains : LoopGains
    time : ndarray (N,)
        Uniform grid.
    sigma, xi, s : ndarray
        σ = z - x (9), the auxiliary state ξ (16) and s (19).
    D : ndarray
        The true compound disturbance D of (6).
    deficit : ndarray
        The Δu the auxiliary system was fed.
    G : ndarray (N, n, n)
        The controller's G(x) along the run.
    s_extra : ndarray
        ṡ - (-Bs - Ls^(p2/q2)) computed from the signals (see
        :func:`sliding_constants`); zero when (23) is exact.
    s_extra_terms : str
        What ``s_extra`` is made of.
    channels : tuple of str, optional
        The channels' names in figures (default ``"0"``, ``"1"``, ...).
    unit : str, optional
        Unit of σ, ξ and s (V is in its square); empty when they have none.
    """

    name: str
    gains: LoopGains
    time: np.ndarray
    sigma: np.ndarray
    xi: np.ndarray
    s: np.ndarray
    D: np.ndarray
    deficit: np.ndarray
    G: np.ndarray
    s_extra: np.ndarray
    s_extra_terms: str
    channels: tuple = ()
    unit: str = ""

    def __post_init__(self):
        if not isinstance(self.gains, LoopGains):
            raise ValueError(f"LoopSignals.gains={self.gains!r}: must be a LoopGains")
        t = np.asarray(self.time, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
            raise ValueError("LoopSignals.time: must be an increasing 1-D grid of >= 2 samples")
        n = np.shape(self.sigma)[0]
        for name in ("sigma", "xi", "s", "D", "deficit", "s_extra"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (n, t.size):
                raise ValueError(
                    f"LoopSignals.{name}: shape {value.shape}, must be ({n}, {t.size})"
                )
            object.__setattr__(self, name, value)
        G = np.asarray(self.G, dtype=float)
        if G.shape != (t.size, n, n):
            raise ValueError(f"LoopSignals.G: shape {G.shape}, must be ({t.size}, {n}, {n})")
        object.__setattr__(self, "G", G)
        object.__setattr__(self, "time", t)
        channels = tuple(self.channels) or tuple(str(i) for i in range(n))
        if len(channels) != n or not all(isinstance(c, str) for c in channels):
            raise ValueError(f"LoopSignals.channels={self.channels!r}: must be {n} names")
        object.__setattr__(self, "channels", channels)

    @property
    def n(self):
        """Number of channels."""
        return self.sigma.shape[0]


def cascade_signals(response, gains=None, options=None, vehicle=None):
    """The slow and fast loops of an NSV cascade run as :class:`LoopSignals`.

    Parameters
    ----------
    response : control.TimeResponseData or ScenarioResult
        From :func:`nsvctl.studies.study.simulate_cascade`, any simulation of
        :func:`nsvctl.nsv_cascade` (outputs and inputs by their names), or the
        :class:`nsvctl.studies.study.ScenarioResult` of :func:`nsvctl.studies.study.run_scenario`
        (whose gain-set name, options and vehicle are then the defaults).
    gains : str or CascadeGains, optional
        The gains of the run (default ``"tuned"``).
    options : CascadeOptions, optional
        The options of the run (its Δ reading decides the slow loop's Δω and
        whether (23) is exact).
    vehicle : Vehicle, optional
        The simulated vehicle, for the true D (default: the §5 vehicle,
        ``Scenario().vehicle``).

    Returns
    -------
    (LoopSignals, LoopSignals)
        Slow (attitude) loop, fast (rate) loop.
    """
    if isinstance(response, ScenarioResult):
        gains = response.gains if gains is None else gains
        options = response.options if options is None else options
        vehicle = response.scenario.vehicle if vehicle is None else vehicle
        response = response.response
    gains = cascade_gains("tuned" if gains is None else gains)
    options = CascadeOptions() if options is None else options
    if not isinstance(options, CascadeOptions):
        raise ValueError(f"options={options!r}: must be a CascadeOptions")
    vehicle = Scenario().vehicle if vehicle is None else vehicle
    if not isinstance(vehicle, Vehicle):
        raise ValueError(f"vehicle={vehicle!r}: must be a Vehicle")
    t = np.asarray(response.time, dtype=float)
    sig = lambda base: signals(response, *signal_names(base, 3))  # noqa: E731
    Omega, omega = signals(response, *ATTITUDE), signals(response, *RATES)
    D = disturbance_signals(response, vehicle)
    D_s, D_f = D[:3], D[3:]
    G_s = np.array([slow_gain(Omega[:, k]) for k in range(t.size)])
    G_f = np.broadcast_to(fast_gain(vehicle.nominal.constants()), (t.size, 3, 3))
    v_omega, omega_c = sig("v_omega"), sig("omega_c")
    filt = {tag: sig(f"Dhat_raw_{tag}") - sig(f"Dhat_{tag}") for tag in ("s", "f")}
    if options.delta == "measured":
        slow_deficit, slow_extra, slow_terms = omega - v_omega, filt["s"], "D̂_raw - D̂"
    else:
        slow_deficit = omega_c - v_omega
        slow_extra = filt["s"] + np.einsum("kij,jk->ik", G_s, omega - omega_c)
        slow_terms = "D̂_raw - D̂ + G_s(ω - sat(v_ω))"
    M_c = signals(response, *MOMENT_NAMES)
    slow = LoopSignals(
        "slow",
        gains.slow,
        t,
        sig("z_s") - Omega,
        sig("xi_s"),
        sig("s_s"),
        D_s,
        slow_deficit,
        G_s,
        slow_extra,
        slow_terms,
        channels=("α", "β", "μ"),
        unit="rad",
    )
    fast = LoopSignals(
        "fast",
        gains.fast,
        t,
        sig("z_f") - omega,
        sig("xi_f"),
        sig("s_f"),
        D_f,
        M_c - sig("v_M"),
        G_f,
        filt["f"],
        "D̂_raw - D̂",
        channels=("p", "q", "r"),
        unit="rad/s",
    )
    return slow, fast


def tsm_loop_signals(response, gains, F, G, n, *, plant_F=None, plant_G=None, name="generic"):
    """A run of :func:`nsvctl.tsm_loop` as :class:`LoopSignals`.

    The true disturbance is D = plant_F(x) - F(x) + (plant_G(x) - G(x)) u + d
    (the loop's definition), with d the input ``d[i]``; Δu = u - v.

    Parameters
    ----------
    response : control.TimeResponseData
        Outputs ``x, z, Dhat, Dhat_raw, xi, s, u, v`` and input ``d``.
    gains : LoopGains
        The loop's gains.
    F, G : callable
        The controller's model (as given to :func:`nsvctl.tsm_loop`).
    n : int
        Order.
    plant_F, plant_G : callable, optional
        The simulated plant (default F, G).
    name : str
        Loop name in the report.

    Returns
    -------
    LoopSignals
    """
    for label, fn in (("F", F), ("G", G), ("plant_F", plant_F), ("plant_G", plant_G)):
        if fn is not None and not callable(fn):
            raise ValueError(f"{label}={fn!r}: must be a callable of the state x")
    plant_F = F if plant_F is None else plant_F
    plant_G = G if plant_G is None else plant_G
    t = np.asarray(response.time, dtype=float)
    sig = lambda base: signals(response, *signal_names(base, n))  # noqa: E731
    x, u, v = (sig(b) for b in ("x", "u", "v"))
    models = [
        model_function(label, f, shape).py
        for label, f, shape in (
            ("F", F, (n,)),
            ("G", G, (n, n)),
            ("plant_F", plant_F, (n,)),
            ("plant_G", plant_G, (n, n)),
        )
    ]

    def value(f, shape, k):
        out = np.empty(shape)
        f(np.ascontiguousarray(x[:, k]), out)
        return out

    Gx = np.array([value(models[1], (n, n), k) for k in range(t.size)])
    D = np.array(
        [
            value(models[2], (n,), k)
            - value(models[0], (n,), k)
            + (value(models[3], (n, n), k) - Gx[k]) @ u[:, k]
            for k in range(t.size)
        ]
    ).T + sig("d")
    return LoopSignals(
        name,
        gains,
        t,
        sig("z") - x,
        sig("xi"),
        sig("s"),
        D,
        u - v,
        Gx,
        sig("Dhat_raw") - sig("Dhat"),
        "D̂_raw - D̂",
        channels=tuple(f"x[{i}]" for i in range(n)),
    )


# ---------------------------------------------------------------------------
# The check
# ---------------------------------------------------------------------------


def _band(x, k0):
    """Largest one-step change of each row of x after sample k0 (the fixed-step band)."""
    return np.max(np.abs(np.diff(x[:, k0:], axis=1)), axis=1, initial=0.0)


def _assumption(block, sig):
    """(holds (n, N) bool, measure (n, N), text) of a block's condition along the run."""
    n = sig.n
    if block == "observer":
        lam = sig.gains.observer.vector("Lambda", n)
        ratio = np.abs(sig.D) / lam[:, None]
        return ratio < 1.0, ratio, "max|D_i|/λ_i"
    if block == "auxiliary":
        theta = sig.gains.auxiliary.vector("theta", n)
        gdu = np.abs(np.einsum("kij,jk->ik", sig.G, sig.deficit))
        limit = theta[:, None] * np.linalg.norm(sig.G, axis=2).T
        ratio = np.divide(gdu, limit, out=np.where(gdu > 0, np.inf, 0.0), where=limit > 0)
        return ratio <= 1.0, ratio, "max|g_i·Δu|/(θ_i‖g_i‖)"
    extra = np.abs(sig.s_extra)
    return extra <= 1e-12, extra, f"max|{sig.s_extra_terms}|"


def _start(holds, time, t0):
    """Sample k0 where the check starts, and whether the condition held from there on."""
    if t0 is not None:
        k0 = min(int(np.searchsorted(time, t0 - 1e-9 * (time[1] - time[0]))), time.size - 1)
        return k0, bool(holds[k0:].all())
    bad = np.flatnonzero(~holds)
    if bad.size == 0:
        return 0, True
    if bad[-1] == time.size - 1:
        return 0, False
    return int(bad[-1]) + 1, True


def _evaluate(time, x, holds, constants, t0):
    """One row: V = Σ x_i²/2 over the rows of x; start, bound, band, measured settling, lag."""
    dt = time[1] - time[0]
    k0, held = _start(holds, time, t0)
    V = 0.5 * np.sum(x**2, axis=0)
    V_band = 0.5 * float(np.sum(_band(x, k0) ** 2))
    t_start, V0 = float(time[k0]), float(V[k0])
    const = constants(V0)
    t_bound = const.settling_time(V0, t_start)
    tail, V_tail = time[k0:], V[k0:]
    inside = V_tail <= V_band
    out = np.flatnonzero(~inside)
    if inside[-1]:
        t_settle = float(tail[out[-1] + 1]) if out.size else t_start
    else:
        t_settle = math.nan
    lag = float(np.max(tail[out] + const.time_to_zero(V_tail[out])) - t_bound) if out.size else 0.0
    lag = max(lag, 0.0)
    if not held:
        verdict = "assumption failed"
    elif lag > dt:
        verdict = "VIOLATED"
    else:
        verdict = "ok" if t_bound <= time[-1] else "ok (run ends before t_s)"
    t_bound_band = t_bound - float(const.time_to_zero(min(V_band, V0)))
    row = dict(
        t0=t_start,
        V0=V0,
        V_band=V_band,
        band=math.sqrt(2 * V_band),
        alpha=const.alpha,
        lam=const.lam,
        gamma=const.gamma,
        t_bound=t_bound,
        t_bound_band=t_bound_band,
        t_settle=t_settle,
        lag=lag,
        inside_bound=bool(lag <= dt),
        held=held,
        verdict=verdict,
    )
    series = dict(
        time=tail,
        V=V_tail,
        envelope=const.envelope(tail, V0, t_start),
        V_band=V_band,
        t_bound=t_bound,
        held=held,
    )
    return row, series, k0


_CHANNEL_NAMES = {"sigma": "σ", "xi": "ξ", "s": "s"}


def _loop_rows(sig, t0):
    """All rows of one loop: each block per channel and as a vector, then the whole loop."""
    const = loop_constants(sig.gains, sig.n)
    rows, series = [], []
    for block in const.blocks:
        x = getattr(sig, block.variable)
        holds, measure, text = _assumption(block.block, sig)
        parts = [(str(i), [i], holds[i], measure[i], c) for i, c in enumerate(block.channels)]
        parts.append(
            ("all", list(range(sig.n)), holds.all(axis=0), measure.max(axis=0), block.vector)
        )
        for label, index, holds_i, measure_i, c in parts:
            row, ser, k0 = _evaluate(sig.time, x[index], holds_i, lambda V0, c=c: c, t0)
            key = dict(loop=sig.name, block=block.block, channel=label)
            rows.append(
                dict(
                    key,
                    variable=_CHANNEL_NAMES[block.variable],
                    condition=block.condition,
                    check=f"{text} = {np.max(measure_i[k0:]):.3g}",
                    **row,
                )
            )
            name = "all" if label == "all" else sig.channels[int(label)]
            series.append(dict(key, name=name, unit=sig.unit, verdict=row["verdict"], **ser))
    x_all = np.vstack([getattr(sig, b.variable) for b in const.blocks])
    holds_all = np.all([_assumption(b.block, sig)[0].all(axis=0) for b in const.blocks], axis=0)
    row, ser, _ = _evaluate(sig.time, x_all, holds_all, const.whole, t0)
    key = dict(loop=sig.name, block="whole (26)", channel="all")
    rows.append(
        dict(
            key,
            variable="σ, ξ, s",
            condition="the three block conditions",
            check="all block conditions",
            **row,
        )
    )
    series.append(dict(key, name="all", unit=sig.unit, verdict=row["verdict"], **ser))
    return rows, series


_TEXT_COLUMNS = [  # (header, row key, format)
    ("loop", "loop", "{}"),
    ("block", "block", "{}"),
    ("ch", "channel", "{}"),
    ("t0 [s]", "t0", "{:.3f}"),
    ("V(t0)", "V0", "{:.3g}"),
    ("band", "band", "{:.2g}"),
    ("t_s bound [s]", "t_bound", "{:.4f}"),
    ("bound in band [s]", "t_bound_band", "{:.4f}"),
    ("t settle [s]", "t_settle", "{:.4f}"),
    ("lag [s]", "lag", "{:.2g}"),
    ("assumption check", "check", "{}"),
    ("held", "held", "{}"),
    ("verdict", "verdict", "{}"),
]


class BoundsReport:
    """Result of :func:`check_bounds`: one row per loop, block and channel.

    Attributes
    ----------
    rows : list of dict
        Keys: ``loop, block, channel`` (``"0".."n-1"``, ``"all"`` for the
        vector V), ``variable``, ``t0`` (start of the check, s), ``V0`` (V(t0)),
        ``V_band`` and ``band`` (V's band and the matching amplitude √(2 V_band)
        of the variable), ``alpha, lam, gamma``, ``t_bound`` (Lemma-1 bound,
        absolute s), ``t_bound_band`` (when the envelope enters the band: the
        bound on ``t_settle``), ``t_settle`` (measured: first sample after which V stays
        in the band; NaN if it does not), ``lag`` (s, see the module notes),
        ``inside_bound`` (lag ≤ dt), ``condition``, ``check`` (the worst value
        of the condition's measure after t0), ``held`` and ``verdict``
        (``"ok"``, ``"VIOLATED"`` or ``"assumption failed"``).
    series : list of dict
        Per row, the time series plotted by :meth:`plot`.
    dt : float
        The step of the run.
    """

    def __init__(self, rows, series, dt):
        self.rows, self.series, self.dt = rows, series, dt

    @property
    def violations(self):
        """Rows whose assumptions held and whose V went above the bound."""
        return [r for r in self.rows if r["verdict"] == "VIOLATED"]

    def _cells(self):
        return [[fmt.format(r[key]) for _, key, fmt in _TEXT_COLUMNS] for r in self.rows]

    def to_markdown(self):
        """The table as Markdown."""
        head = [h for h, _, _ in _TEXT_COLUMNS]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += [
            "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"
            for cells in self._cells()
        ]
        return "\n".join(lines)

    def to_text(self):
        """The table as aligned plain text."""
        table = [[h for h, _, _ in _TEXT_COLUMNS]] + self._cells()
        widths = [max(len(row[j]) for row in table) for j in range(len(table[0]))]
        return "\n".join(
            "  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in table
        )

    def _panel(self, ax, loop, block, floor, span):
        shown = [
            s
            for s in self.series
            if (s["loop"], s["block"]) == (loop, block)
            and (s["channel"] != "all" or block.startswith("whole"))
        ]
        zero_label = "first $V = 0$"
        for color, s in zip(COLORS, shown):
            ok = s["verdict"].startswith("ok")
            width = 1.0 if ok else 1.8  # a failed row stands out
            label = f"{s['name']}" + ("" if ok else f" ({s['verdict']})")
            V, envelope = (np.where(v > 0, v, np.nan) for v in (s["V"], s["envelope"]))
            ax.semilogy(s["time"], V, color=color, lw=width, label=label)
            ax.semilogy(s["time"], envelope, color=color, lw=width, ls="--")
            zero = np.flatnonzero(s["V"] <= 0)
            if zero.size:  # V = 0 has no place on a log axis: mark where it first reaches it
                ax.plot(
                    [s["time"][zero[0]]],
                    [floor],
                    "v",
                    color=color,
                    ms=6,
                    clip_on=False,
                    label=zero_label,
                )
                zero_label = None  # one legend entry per panel
            if s["V_band"] > 0:
                ax.axhline(s["V_band"], color=color, lw=0.8, ls=":")
            if np.isfinite(s["t_bound"]) and s["t_bound"] <= s["time"][-1]:
                ax.axvline(s["t_bound"], color=color, alpha=0.5, lw=0.8)
        ax.set_title(f"{loop} loop: {block}", fontsize=9)
        ax.set_xlabel("$t$ (s)")
        unit = shown[0]["unit"] if shown else ""
        ax.set_ylabel(
            f"$V$ ({unit}²)" if unit and "/" not in unit else f"$V$ (({unit})²)" if unit else "$V$"
        )
        ax.set_xlim(*span)
        ax.set_ylim(bottom=floor)
        ax.grid(alpha=0.3, lw=0.5)
        ax.legend(fontsize=7, loc="upper right")

    def plot(self, path=None, dpi=DPI, *, ax=None):
        """V(t) (solid) against the Lemma-1 envelope (dashed) and the band (dotted), log scale.

        One panel per loop and block (the channels, plus the whole loop (26)),
        lettered (a), (b), ...; the bound t_s of each channel is a vertical
        line.  Channels are named (α, β, μ; p, q, r in the §5 cascade), V is in
        the square of the variables' unit.  Rows that are not ok (an assumption
        failed, a violation) are drawn thicker and their verdict is in the
        legend.  Every panel has the same time axis.  V = 0 (exact sign()
        reaches it) is not drawn on the log axis: a triangle on the lower edge
        marks the first sample at which a channel's V is 0.

        Parameters
        ----------
        path : str, optional
            Also write the figure there (the format follows the extension).
        dpi : int
            Resolution of a PNG.
        ax : array_like of matplotlib.axes.Axes, optional
            Draw there (loops × the largest number of blocks of a loop)
            instead of a new figure.

        Returns
        -------
        matplotlib.figure.Figure
        """
        layout = {}
        for s in self.series:
            blocks = layout.setdefault(s["loop"], [])
            if s["block"] not in blocks:
                blocks.append(s["block"])
        ncols = max(len(blocks) for blocks in layout.values())
        height = 3.4 * len(layout)  # margins in inches: 0.5 below, 0.65 above the panels
        fig, axes = figure_axes(
            ax,
            (len(layout), ncols),
            (4.2 * ncols, height),
            dict(bottom=0.5 / height, top=1 - 0.65 / height, hspace=0.5, wspace=0.3),
        )
        positive = [s["V_band"] for s in self.series if s["V_band"] > 0]
        floor = 1e-3 * min(positive) if positive else 1e-30
        span = (min(s["time"][0] for s in self.series), max(s["time"][-1] for s in self.series))
        for r, (loop, blocks) in enumerate(layout.items()):
            for j, block in enumerate(blocks):
                self._panel(axes[r][j], loop, block, floor, span)
            for a in axes[r][len(blocks) :]:
                a.set_visible(False)
        label_panels([a for a in axes.reshape(-1) if a.get_visible()])
        if ax is None:
            fig.suptitle(
                "$V(t)$ (solid), Lemma-1 envelope (dashed), fixed-step band (dotted), "
                "bound $t_s$ (vertical)",
                fontsize=9,
            )
        if path is not None:
            fig.savefig(path, dpi=dpi)
        return fig


def check_bounds(*loops, t0=None):
    """Check the Lemma-1 bounds of every block and channel of one or more loops along a run.

    Parameters
    ----------
    *loops : LoopSignals
        From :func:`cascade_signals` or :func:`tsm_loop_signals`.
    t0 : float, optional
        Start of the check (s).  ``None`` (default): per row, the first sample
        after which that row's condition holds to the end of the run (the
        bound of Lemma 1 needs (4) only for t > t0, so this is the earliest
        start the lemma allows; the start of the run when the condition never
        fails, and the start of the run, flagged, when it still fails at the
        end).  A number: the same start for every row, and a condition that
        fails anywhere after it flags the row.

    Returns
    -------
    BoundsReport
    """
    if not loops or not all(isinstance(sig, LoopSignals) for sig in loops):
        raise ValueError(f"loops={loops!r}: must be one or more LoopSignals")
    if t0 is not None:
        check_finite("t0", t0)
        for sig in loops:
            if not sig.time[0] <= t0 <= sig.time[-1]:
                raise ValueError(
                    f"t0={t0!r}: must lie in the run [{sig.time[0]}, {sig.time[-1]}] s"
                )
    rows, series = [], []
    for sig in loops:
        r, s = _loop_rows(sig, t0)
        rows += r
        series += s
    return BoundsReport(rows, series, float(loops[0].time[1] - loops[0].time[0]))


def check_cascade(response, gains=None, options=None, vehicle=None, t0=None):
    """:func:`check_bounds` on an NSV cascade run (see :func:`cascade_signals` for the arguments).

    Parameters
    ----------
    response : control.TimeResponseData or ScenarioResult
        A run of the cascade, as in :func:`cascade_signals`.
    gains : str or CascadeGains, optional
        The gains of the run (default ``"tuned"``).
    options : CascadeOptions, optional
        The options of the run.
    vehicle : Vehicle, optional
        The simulated vehicle (default: the §5 vehicle).
    t0 : float, optional
        Start of the check (s), as in :func:`check_bounds`.

    Returns
    -------
    BoundsReport
    """
    return check_bounds(*cascade_signals(response, gains, options, vehicle), t0=t0)


# ---------------------------------------------------------------------------
# The paper study
# ---------------------------------------------------------------------------


def simulate_observer_transient(
    scenario=None,
    gains="tuned",
    options=None,
    sigma0_deg=SIGMA0_DEG,
    *,
    engine="auto",
    memory_limit=MEMORY_LIMIT_BYTES,
):
    """The §4 cascade on a scenario with both TSMDOs started off their surfaces.

    By default :func:`nsvctl.studies.study.simulate_cascade` starts the observers at
    z(0) = x(0), σ(0) = 0, where Theorem 1's bound is trivially 0; this runs it
    with z(0) = x(0) + σ0 (its ``sigma0``, given here in degrees) to show their
    finite-time transient.  s(0) = z(0) - y_d(0) changes by σ0 too.  Simulated
    with the scenario's method and step.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: the §5 case.
    gains : str or CascadeGains
    options : CascadeOptions, optional
    sigma0_deg : sequence of 6 float
        σ_s(0) in deg, then σ_f(0) in deg/s.
    engine : str
        ``"auto"``/``"compiled"``: the compiled loop; ``"blocks"``: the python-control
        interconnection with :func:`nsvctl.simulate` (same loop, same result).
    memory_limit : float
        Largest size (bytes) of the response (:func:`nsvctl.studies.study.check_results_memory`).

    Returns
    -------
    control.TimeResponseData

    Raises
    ------
    ValueError
        Bad ``sigma0_deg``, or a response larger than ``memory_limit``: before
        anything is compiled or run.
    """
    offset = np.radians(np.asarray(sigma0_deg, dtype=float))
    if offset.shape != (6,) or not np.all(np.isfinite(offset)):
        raise ValueError(f"sigma0_deg={sigma0_deg!r}: must be 6 finite values (deg, deg/s)")
    scenario = Scenario() if scenario is None else scenario
    recording = check_results_memory(
        scenario_system(scenario, gains, options), scenario, memory_limit=memory_limit
    )
    return simulate_cascade(
        scenario, gains, options, engine=engine, sigma0=offset, max_bytes=recording.max_bytes
    )
