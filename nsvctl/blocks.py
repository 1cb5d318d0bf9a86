"""The paper's blocks as python-control `NonlinearIOSystem` factories.

Each factory binds its own gains and functions when it is called (python-control
shares one parameter namespace across an interconnection, so nothing here reads
``params``), names every signal, and calls the kernel of :mod:`nsvctl.kernels`
that carries the equation.  Blocks know nothing of the NSV: they take ``n``, the
gains and the user's ``F(x)`` and ``G(x)``.

Signal names: every ``*_name`` argument is either a base name (expanded to
``name[0] ... name[n-1]``) or an explicit list of ``n`` names.
"""

import numpy as np
import control

from . import kernels
from .params import (ObserverGains, AuxiliaryGains, LawGains, SaturationLimits,
                     DELTA_READINGS, _check_nonnegative)

__all__ = ["affine_plant", "saturation", "tsm_observer", "auxiliary_system", "tsm_law",
           "first_order_filter", "signal_names"]


def signal_names(spec, n, what="signal"):
    """Expand a base name to ``[base[0], ..., base[n-1]]``, or check a list of n names."""
    if isinstance(spec, str):
        return [f"{spec}[{i}]" for i in range(n)]
    names = list(spec)
    if len(names) != n or not all(isinstance(s, str) for s in names):
        raise ValueError(f"{what}={spec!r}: must be a base name or a list of n={n} names")
    return names


def _check_n(n):
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
        raise ValueError(f"n={n!r}: must be a positive integer")
    return int(n)


def _check_type(name, value, cls):
    if not isinstance(value, cls):
        raise ValueError(f"{name}={value!r}: must be an instance of {cls.__name__}")


def _check_callable(name, value):
    if not callable(value):
        raise ValueError(f"{name}={value!r}: must be a callable of the state x")


def _vec(x):
    return np.ascontiguousarray(x, dtype=float)


def _checked_functions(n, F, G):
    """Wrap user F, G so that they return float arrays of shape (n,) and (n, n)."""
    _check_callable("F", F)
    _check_callable("G", G)

    def F_checked(x):
        value = _vec(F(x))
        if value.shape != (n,):
            raise ValueError(f"F(x) returned shape {value.shape}: must be ({n},)")
        return value

    def G_checked(x):
        value = _vec(G(x))
        if value.shape != (n, n):
            raise ValueError(f"G(x) returned shape {value.shape}: must be ({n}, {n})")
        return value

    return F_checked, G_checked


def affine_plant(n, F, G, *, x_name="x", u_name="u", d_name="d", name="plant"):
    """The uncertain MIMO system (6), ẋ = F(x) + G(x) u + d, y = x.

    Parameters
    ----------
    n : int
        Order (states = inputs = n).
    F, G : callable
        The *true* drift ``F(x) -> (n,)`` and gain ``G(x) -> (n, n)``.  A model
        error ΔF is simulated by giving here a drift that differs from the one
        the controller blocks get.
    x_name, u_name, d_name : str or list of str
        Names of the state/output x, the control input u and the additive
        disturbance d.
    name : str
        System name.
    """
    n = _check_n(n)
    F, G = _checked_functions(n, F, G)

    def updfcn(t, x, u, params):
        x = _vec(x)
        return kernels.affine_derivative(F(x), kernels.matvec(G(x), _vec(u[:n])), _vec(u[n:]))

    xn = signal_names(x_name, n, "x_name")
    return control.nlsys(updfcn, lambda t, x, u, params: x, name=name, states=xn, outputs=xn,
                         inputs=signal_names(u_name, n, "u_name") + signal_names(d_name, n, "d_name"))


def saturation(n, limits, *, input_name="v", output_name="u", name="saturation"):
    """Nonsymmetric saturation (3)/(7) as a static block.

    Parameters
    ----------
    n : int
        Number of channels.
    limits : SaturationLimits
        Per-channel upper (> 0) and lower (< 0) levels.
    input_name, output_name : str or list of str
        Signal names of v (input) and sat(v) (output).
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem

    Examples
    --------
    >>> import nsvctl
    >>> sat = nsvctl.saturation(2, nsvctl.SaturationLimits(1.0, -2.0))
    >>> sat.output(0, [], [5.0, -5.0])
    array([ 1., -2.])
    """
    n = _check_n(n)
    _check_type("limits", limits, SaturationLimits)
    upper, lower = limits.arrays(n)
    return control.nlsys(
        None, lambda t, x, u, params: kernels.saturate(_vec(u), upper, lower),
        inputs=signal_names(input_name, n, "input_name"),
        outputs=signal_names(output_name, n, "output_name"), name=name)


def tsm_observer(n, gains, F, G, *, phi=0.0, x_name="x", u_name="u", z_name="z",
                 dhat_name="Dhat", name="tsm_observer"):
    """Terminal-sliding-mode disturbance observer (9)-(11) for n channels.

    States z (10); σ = z - x (9); output D̂ (11) and z.

    Parameters
    ----------
    n : int
        Order of the system ẋ = F(x) + G(x) u + D.
    gains : ObserverGains
        K, Λ, Γ and the exponent p0/q0.
    F, G : callable
        ``F(x) -> (n,)`` and ``G(x) -> (n, n)``, the known model.
    phi : float
        Boundary layer of sign() (0 = exact sign).
    x_name, u_name : str or list of str
        Input signals: the measured state x and the applied input u.
    z_name, dhat_name : str or list of str
        Names of the state/output z and of the output D̂.
    name : str
        System name.

    Notes
    -----
    D - D̂ = -σ̇ (15): once σ is held at zero, D̂ equals D in the equivalent-control
    sense (its average); with exact sign() the raw D̂ keeps switching by about
    ±(λ_i + |F_i|) each step, hence the low-pass filter of Remark 2.
    Start the observer at z(0) = x(0) (σ(0) = 0) unless you study its transient.
    """
    n = _check_n(n)
    _check_type("gains", gains, ObserverGains)
    _check_nonnegative("phi", phi)
    F, G = _checked_functions(n, F, G)
    k, lam, tau = gains.vector("k", n), gains.vector("lam", n), gains.vector("tau", n)
    p, q, phi = gains.p, gains.q, float(phi)

    def injection(z, x, Fx):
        return kernels.observer_injection(_vec(z) - x, Fx, k, lam, tau, p, q, phi)  # (9)

    def updfcn(t, z, u, params):
        x, uu = _vec(u[:n]), _vec(u[n:])
        return kernels.observer_state_derivative(injection(z, x, F(x)),
                                                 kernels.matvec(G(x), uu))

    def outfcn(t, z, u, params):
        x = _vec(u[:n])
        Fx = F(x)
        return np.concatenate([kernels.observer_estimate(injection(z, x, Fx), Fx), z])

    zn = signal_names(z_name, n, "z_name")
    return control.nlsys(
        updfcn, outfcn, name=name, states=zn,
        inputs=signal_names(x_name, n, "x_name") + signal_names(u_name, n, "u_name"),
        outputs=signal_names(dhat_name, n, "dhat_name") + zn)


def auxiliary_system(n, gains, G, *, phi=0.0, delta="saturation", limits=None,
                     x_name="x", v_name="v", u_name="u", xi_name="xi",
                     name="auxiliary_system"):
    """Auxiliary system (16) that absorbs the saturation deficit Δu.

    ξ̇ = -M ξ - W ξ^(p1/q1) - θ g sign(ξ) + G(x) Δu,  g = diag(‖g_i(x)‖).

    Parameters
    ----------
    n : int
        Number of channels.
    gains : AuxiliaryGains
        M, W, θ and the exponent p1/q1.
    G : callable
        ``G(x) -> (n, n)``.
    phi : float
        Boundary layer of sign(ξ) (0 = exact sign).
    delta : {"saturation", "measured"}
        Reading of Δu (paper note 2).  ``"saturation"``: Δu = sat(v) - v,
        computed inside from ``limits``; inputs x and v.  ``"measured"``:
        Δu = u - v with the measured u (the literal (31), Δω = ω - v_ω); inputs
        x, v and u.
    limits : SaturationLimits
        Required with ``delta="saturation"``.
    x_name, v_name, u_name, xi_name : str or list of str
        Signal names.
    name : str
        System name.
    """
    n = _check_n(n)
    _check_type("gains", gains, AuxiliaryGains)
    _check_nonnegative("phi", phi)
    _check_callable("G", G)
    _, G = _checked_functions(n, lambda x: np.zeros(n), G)
    if delta not in DELTA_READINGS:
        raise ValueError(f"delta={delta!r}: must be one of {DELTA_READINGS}")
    m, w, theta = gains.vector("m", n), gains.vector("w", n), gains.vector("theta", n)
    p, q, phi = gains.p, gains.q, float(phi)
    inputs = signal_names(x_name, n, "x_name") + signal_names(v_name, n, "v_name")
    if delta == "saturation":
        if not isinstance(limits, SaturationLimits):
            raise ValueError(f"limits={limits!r}: delta='saturation' needs the SaturationLimits")
        upper, lower = limits.arrays(n)

        def deficit(u):
            v = _vec(u[n:2 * n])
            return kernels.saturate(v, upper, lower) - v
    else:
        inputs += signal_names(u_name, n, "u_name")

        def deficit(u):
            return _vec(u[2 * n:]) - _vec(u[n:2 * n])

    def updfcn(t, xi, u, params):
        Gx = G(_vec(u[:n]))
        damping = kernels.auxiliary_damping(_vec(xi), kernels.row_norms(Gx), m, w, theta, p, q,
                                            phi)
        return kernels.auxiliary_derivative(damping, kernels.matvec(Gx, deficit(u)))

    xin = signal_names(xi_name, n, "xi_name")
    return control.nlsys(updfcn, lambda t, xi, u, params: xi, name=name,
                         states=xin, inputs=inputs, outputs=xin)


def tsm_law(n, auxiliary_gains, law_gains, F, G, *, phi=0.0, x_name="x", z_name="z",
            dhat_name="Dhat", xi_name="xi", yd_name="yd", dyd_name="dyd", v_name="v",
            s_name="s", name="tsm_law"):
    """TSM tracking law (21) with sliding variable (19), as a static block.

    Parameters
    ----------
    n : int
        Number of channels.
    auxiliary_gains : AuxiliaryGains
        M, W, θ, p1/q1: the law repeats the auxiliary system's damping term.
    law_gains : LawGains
        B, L and p2/q2.
    F, G : callable
        The known model ``F(x) -> (n,)``, ``G(x) -> (n, n)`` (G invertible).
    phi : float
        Boundary layer of sign(ξ) (0 = exact sign).
    x_name, z_name, dhat_name, xi_name, yd_name, dyd_name : str or list of str
        Inputs: state, observer state, disturbance estimate, auxiliary state,
        reference and its derivative.
    v_name, s_name : str or list of str
        Outputs: the commanded input v (before saturation) and s.
    name : str
        System name.
    """
    n = _check_n(n)
    _check_type("auxiliary_gains", auxiliary_gains, AuxiliaryGains)
    _check_type("law_gains", law_gains, LawGains)
    _check_nonnegative("phi", phi)
    F, G = _checked_functions(n, F, G)
    m, w, theta = (auxiliary_gains.vector(k, n) for k in ("m", "w", "theta"))
    b, l = law_gains.vector("b", n), law_gains.vector("l", n)
    p1, q1, p2, q2 = auxiliary_gains.p, auxiliary_gains.q, law_gains.p, law_gains.q
    phi = float(phi)

    def outfcn(t, _, u, params):
        x, z, dhat, xi, yd, dyd = (_vec(u[i * n:(i + 1) * n]) for i in range(6))
        Gx = G(x)
        s = kernels.sliding_variable(z, yd, xi)                                  # (19)
        damping = kernels.auxiliary_damping(xi, kernels.row_norms(Gx), m, w, theta, p1, q1, phi)
        v = kernels.tsm_control(Gx, kernels.tsm_law_sum(F(x), dyd, dhat, damping, s, b, l,
                                                        p2, q2))                  # (21)
        return np.concatenate([v, s])

    inputs = []
    for spec, what in ((x_name, "x_name"), (z_name, "z_name"), (dhat_name, "dhat_name"),
                       (xi_name, "xi_name"), (yd_name, "yd_name"), (dyd_name, "dyd_name")):
        inputs += signal_names(spec, n, what)
    return control.nlsys(None, outfcn, name=name, inputs=inputs,
                         outputs=signal_names(v_name, n, "v_name") + signal_names(s_name, n, "s_name"))


def first_order_filter(n, tau, *, input_name="u", output_name="y", rate_name=None,
                       name="first_order_filter"):
    """First-order lag ẏ = (u - y)/τ per channel (Remark 2's D̂ filter, the ω_d command filter).

    Parameters
    ----------
    n : int
        Number of channels.
    tau : float
        Time constant (s), >= 0.  ``tau = 0`` gives a static pass-through
        (y = u), the "filter off" setting; it then has no rate output.
    input_name, output_name : str or list of str
        Signal names of u and y (y is also the state name).
    rate_name : str or list of str, optional
        If given, ẏ is output too under this name (the command filter's ω̇_d).
    name : str
        System name.
    """
    n = _check_n(n)
    _check_nonnegative("tau", tau)
    tau = float(tau)
    inputs = signal_names(input_name, n, "input_name")
    outputs = signal_names(output_name, n, "output_name")
    if tau == 0.0:
        if rate_name is not None:
            raise ValueError(f"tau=0 with rate_name={rate_name!r}: a pass-through has no rate output")
        return control.nlsys(None, lambda t, x, u, params: _vec(u), name=name,
                             inputs=inputs, outputs=outputs)

    def updfcn(t, y, u, params):
        return kernels.first_order_filter_derivative(_vec(u), _vec(y), tau)

    if rate_name is None:
        outfcn = lambda t, y, u, params: y  # noqa: E731
    else:
        outputs = outputs + signal_names(rate_name, n, "rate_name")

        def outfcn(t, y, u, params):
            return np.concatenate([y, kernels.first_order_filter_derivative(_vec(u), _vec(y), tau)])

    return control.nlsys(updfcn, outfcn, name=name, states=signal_names(output_name, n),
                         inputs=inputs, outputs=outputs)
