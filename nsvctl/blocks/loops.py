"""Closed TSM loops: the controller of one loop and the generic MIMO TSM loop of §3.

Built from the blocks of :mod:`nsvctl.blocks.paper` by :func:`tsm_controller_blocks`, joined
by signal name with `control.interconnect`; the §4 cascade around a vehicle's plant is
:mod:`nsvctl.vehicles.cascade`.
"""

import warnings

import control

from . import paper
from .paper import signal_names, DEFAULT_PHI
from .params import LoopGains, SaturationLimits, DELTA_READINGS, LAWS
from ..validate import check_choice, check_nonnegative
from ..engine.simulate import hold_unconnected
from ..engine.signals import initial_state

__all__ = ["tsm_controller_blocks", "tsm_loop", "initial_state"]

#: The names of the §4 cascade, moved to :mod:`nsvctl.vehicles.cascade` (aliases removed in
#: 0.5.0).
MOVED = (
    "nsv_cascade",
    "cascade_blocks",
    "CASCADE_INPUTS",
    "CASCADE_OUTPUTS",
    "vehicle_outputs",
    "plant_block",
    "plant_state_values",
    "COMMAND_NAMES",
    "COMMAND_RATE_NAMES",
    "ATTITUDE",
    "RATES",
)


def tsm_controller_blocks(
    n,
    F,
    G,
    gains,
    limits,
    *,
    phi=DEFAULT_PHI,
    tau_d=0.0,
    delta="saturation",
    delta_parameter=False,
    law="tsm",
    x="x",
    u="u",
    v="v",
    yd="yd",
    dyd="dyd",
    tag="",
):
    """The controller of one TSM loop: TSMDO (9)-(11), D̂ filter, auxiliary system (16), law (21)
    (or its super-twisting variant).

    Parameters
    ----------
    n : int
        Loop order.
    F, G : callable
        The controller's (nominal) model ``F(x)``, ``G(x)`` (or their in-place
        forms, see :mod:`nsvctl.blocks.paper`).
    gains : LoopGains
        Observer, auxiliary-system and law gains.
    limits : SaturationLimits
        Saturation levels on v (used by the ``"saturation"`` Δ reading).
    phi, tau_d, delta
        Boundary layer of every sign(), D̂ filter time constant (0 = off), and
        the Δ reading (``"saturation"``: sat(v) - v; ``"measured"``: u - v).
    delta_parameter : bool
        The reading as a parameter of the auxiliary system (one compiled loop
        for both; it then reads ``u`` too), see :func:`nsvctl.blocks.paper.auxiliary_system`.
    law : {"tsm", "super_twisting"}
        The law block: :func:`nsvctl.blocks.paper.tsm_law` (21), named ``tsm_law{tag}``, or
        :func:`nsvctl.blocks.paper.super_twisting_law`, named ``super_twisting_law{tag}``
        (state ``w{tag}``).
    x, u, v, yd, dyd : str or list of str
        Signals the controller reads (state x, applied input u, reference and
        its rate) and the command v it writes.
    tag : str
        Suffix of the internal signal and block names (``z{tag}``,
        ``Dhat{tag}``, ``Dhat_raw{tag}``, ``xi{tag}``, ``s{tag}``), so that two
        loops can live in one interconnection.

    Returns
    -------
    list of nsvctl.engine.system.CompiledSystem
    """
    if not isinstance(gains, LoopGains):
        raise ValueError(f"gains={gains!r}: must be a LoopGains")
    check_nonnegative("tau_d", tau_d)
    check_choice("law", law, LAWS)
    law_signals = dict(
        inputs={
            "x": x,
            "z": f"z{tag}",
            "Dhat": f"Dhat{tag}",
            "xi": f"xi{tag}",
            "damping": f"damping{tag}",
            "yd": yd,
            "dyd": dyd,
        },
        outputs={"v": v, "s": f"s{tag}"},
    )
    if law == "tsm":
        law_block = paper.tsm_law(n, F, G, gains.law, name=f"tsm_law{tag}", **law_signals)
    else:
        law_block = paper.super_twisting_law(
            n,
            F,
            G,
            gains.law,
            phi=phi,
            states=f"w{tag}",
            name=f"super_twisting_law{tag}",
            **law_signals,
        )
    return [
        paper.tsm_observer(
            n,
            F,
            G,
            gains.observer,
            phi=phi,
            inputs={"x": x, "u": u},
            outputs={"Dhat": f"Dhat_raw{tag}", "z": f"z{tag}"},
            name=f"tsm_observer{tag}",
        ),
        paper.first_order_filter(
            n, tau_d, inputs=f"Dhat_raw{tag}", outputs=f"Dhat{tag}", name=f"dhat_filter{tag}"
        ),
        paper.auxiliary_system(
            n,
            G,
            gains.auxiliary,
            phi=phi,
            delta=delta,
            limits=limits,
            delta_parameter=delta_parameter,
            inputs={"x": x, "v": v, **({"u": u} if delta == "measured" or delta_parameter else {})},
            outputs={"xi": f"xi{tag}", "damping": f"damping{tag}"},
            name=f"auxiliary_system{tag}",
        ),
        law_block,
    ]


def _loop_signals(n, tag, x_name):
    names = signal_names(x_name, n)
    for base in ("z", "Dhat", "Dhat_raw", "xi", "s"):
        names += signal_names(f"{base}{tag}", n)
    return names


def tsm_loop(
    n,
    F,
    G,
    gains,
    limits,
    *,
    plant_F=None,
    plant_G=None,
    phi=DEFAULT_PHI,
    tau_d=0.0,
    delta="saturation",
    law="tsm",
    name="tsm_loop",
):
    """The closed loop of §3 for ẋ = F(x) + G(x) u + D with input saturation (7).

    Plant (6) → TSMDO (9)-(11) → [D̂ filter] → TSM law (21) with the auxiliary
    system (16) → saturation (7) → plant.  With numba-compiled F and G it runs
    compiled (:func:`nsvctl.simulate`); with plain Python ones on the
    python-control path.

    Parameters
    ----------
    n : int
        Order.
    F, G : callable
        The known model, ``F(x) -> (n,)`` and ``G(x) -> (n, n)`` (G invertible),
        or their in-place forms ``F(x, out)``, ``G(x, out)``.
    gains : LoopGains
        Gains of observer, auxiliary system and law.
    limits : SaturationLimits
        Input saturation levels (lower < 0 < upper).
    plant_F, plant_G : callable, optional
        The true drift and gain of the simulated plant (default: F and G).
        D = plant_F - F + (plant_G - G) u + d is what the observer estimates.
    phi : float
        Boundary layer of every sign() (0 = exact sign).
    tau_d : float
        Time constant of the D̂ low-pass filter (0 = off, the default).
    delta : {"saturation", "measured"}
        Δu reading of the auxiliary system; in this loop the applied u is
        sat(v), so both readings give the same Δu.
    law : {"tsm", "super_twisting"}
        The law (21) or its super-twisting variant (:func:`tsm_controller_blocks`).
    name : str
        System name.

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``yd[i]``, ``dyd[i]`` (reference and its rate) and ``d[i]``
        (additive disturbance); outputs ``x, z, Dhat, Dhat_raw, xi, s, u, v``
        (each ``[0..n-1]``).  Start it with :func:`initial_state`.

    Examples
    --------
    >>> import numpy as np, nsvctl
    >>> F = lambda x: np.array([-x[0] + x[1] ** 2, -x[1]])
    >>> G = lambda x: np.eye(2)
    >>> loop = nsvctl.tsm_loop(2, F, G, nsvctl.LoopGains(),
    ...                        nsvctl.SaturationLimits(5.0, -5.0))
    >>> loop.ninputs, loop.nstates
    (6, 6)
    """
    if delta not in DELTA_READINGS:
        raise ValueError(f"delta={delta!r}: must be one of {DELTA_READINGS}")
    if not isinstance(limits, SaturationLimits):
        raise ValueError(f"limits={limits!r}: must be a SaturationLimits")
    plant = paper.affine_plant(
        n, F if plant_F is None else plant_F, G if plant_G is None else plant_G, name="plant"
    )
    syslist = [plant, paper.saturation(n, limits, inputs="v", outputs="u")]
    syslist += tsm_controller_blocks(
        n, F, G, gains, limits, phi=phi, tau_d=tau_d, delta=delta, law=law
    )
    inputs = signal_names("yd", n) + signal_names("dyd", n) + signal_names("d", n)
    outputs = _loop_signals(n, "", "x") + signal_names("u", n) + signal_names("v", n)
    return hold_unconnected(
        control.interconnect(
            syslist,
            inplist=inputs,
            outlist=outputs,
            inputs=inputs,
            outputs=outputs,
            name=name,
            check_unused=False,
        )
    )


def __getattr__(name):
    """The §4 cascade's names at their old path: warn, and give those of
    :mod:`nsvctl.vehicles.cascade`."""
    if name not in MOVED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"nsvctl.blocks.loops.{name} is deprecated and will be removed in 0.5.0: "
        f"use nsvctl.vehicles.cascade.{name}",
        DeprecationWarning,
        stacklevel=2,
    )
    from ..vehicles import cascade

    return getattr(cascade, name)
