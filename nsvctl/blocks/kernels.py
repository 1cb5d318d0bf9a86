"""Kernels: the paper's equations as plain compiled functions.

Every block of nsvctl (the `NonlinearIOSystem` wrappers in :mod:`nsvctl.blocks.paper`)
and every fast simulation path calls these functions; no equation is typed
anywhere else.  Each kernel cites the equation it implements (numbers are those
of Chen, Ren, Wu and Jiang).

Two kinds of kernel:

* **channel-wise** kernels (most of them) are written with numpy's elementwise
  operations, so the same function takes arrays (one entry per channel, as the
  blocks call them) or floats (one channel, as the compiled engine calls them
  in a loop over channels, without allocating anything);
* **matrix** kernels (:func:`matvec`, :func:`row_norms`, :func:`linear_solve`,
  :func:`tsm_control`, :func:`sinusoid_value`, :func:`sinusoid_rate`) take an
  optional ``out`` (and ``work``) array to write into; without them they
  return new arrays.

An equation that needs a product G(x) u takes the product as an argument
(``Gu``, ``G_delta_u``), so that the caller forms it once with :func:`matvec`.

The kernels are compiled with numba (:data:`nsvctl.engine.compiled.COMPILE`; the
small ones are inlined into compiled callers).  They take floats and float
arrays only.  Set ``NUMBA_DISABLE_JIT=1`` to run them as plain Python (e.g. for
debugging).
"""

import numpy as np
from numba import njit

from ..engine.compiled import COMPILE

__all__ = [
    "odd_power",
    "switch",
    "saturate",
    "observer_injection",
    "observer_state_derivative",
    "observer_estimate",
    "matvec",
    "row_norms",
    "auxiliary_damping",
    "auxiliary_derivative",
    "sliding_variable",
    "equivalent_law_sum",
    "tsm_law_sum",
    "super_twisting_law_sum",
    "super_twisting_integral_derivative",
    "linear_solve",
    "tsm_control",
    "first_order_filter_derivative",
    "sinusoid_value",
    "sinusoid_rate",
    "affine_derivative",
    "model_residual",
]


# ---------------------------------------------------------------- channel-wise


@njit(**COMPILE, inline="always")
def affine_derivative(F, Gu, D):
    """The plant of §3, eq. (6): ẋ = F(x) + G(x) u + D(x, t), given G(x) u.

    Parameters
    ----------
    F, Gu, D : float or ndarray
        F(x), G(x) u and D, per channel.

    Returns
    -------
    float or ndarray
        ẋ.
    """
    return F + Gu + D


@njit(**COMPILE, inline="always")
def model_residual(dx, F, Gu):
    """The compound disturbance of (6) along a trajectory: D = ẋ - F(x) - G(x) u.

    What the TSMDO (9)-(11) estimates (its D̂ → D); with ``dx`` from the true
    plant and F, G u of the controller's model.

    Parameters
    ----------
    dx, F, Gu : float or ndarray
        ẋ, F(x) and G(x) u, per channel.

    Returns
    -------
    float or ndarray
        D.
    """
    return dx - F - Gu


@njit(**COMPILE, inline="always")
def odd_power(x, p, q):
    """Real odd root x^(p/q) = sign(x)|x|^(p/q) for odd p, q (``docs/reading.md``, item 1).

    Parameters
    ----------
    x : float or ndarray
        Argument (any sign).
    p, q : int or float
        Odd positive integers, p < q.

    Returns
    -------
    float or ndarray
    """
    return np.sign(x) * np.abs(x) ** (p / q)


@njit(**COMPILE, inline="always")
def switch(x, phi):
    """The switching function that stands for sign() in (10), (11), (16), (21).

    ``phi == 0`` gives the exact ``sign(x)``; ``phi > 0`` the boundary layer
    ``sat(x / phi)``, which equals sign(x) for ``|x| >= phi``.

    Parameters
    ----------
    x : float or ndarray
    phi : float
        Boundary layer (>= 0; 0: the exact sign).

    Returns
    -------
    float or ndarray
        In [-1, 1].

    Notes
    -----
    The paper's finite-time arguments need the exact sign: inside ``|x| < phi``
    the switching term is the linear gain x/φ, so with ``phi > 0`` every loop
    that uses it converges to a neighbourhood whose size is set by φ (not by
    the step dt), asymptotically, not in finite time (``docs/reading.md``, item 8).
    """
    if phi == 0.0:
        return np.sign(x)
    return np.minimum(np.maximum(x / phi, -1.0), 1.0)


@njit(**COMPILE, inline="always")
def saturate(v, upper, lower):
    """Nonsymmetric saturation, eqs. (3) and (7): clip each v_i to [lower_i, upper_i].

    Parameters
    ----------
    v : float or ndarray
        The command.
    upper, lower : float or ndarray
        The limits.

    Returns
    -------
    float or ndarray
    """
    return np.minimum(np.maximum(v, lower), upper)


@njit(**COMPILE, inline="always")
def observer_injection(sigma, F, k, lam, tau, p, q, phi):
    """Common part of (10) and (11): -K σ - Λ sign(σ) - Γ σ^(p0/q0) - |F(x)| sign(σ),
    with σ = z - x (9).

    σ reaches 0 in finite time (and D̂ equals D in the equivalent-control sense)
    only with the exact sign (``phi = 0``) in continuous time; sampled with a
    step dt it is held to O(dt) and the raw D̂ switches by ±(Λ + |F|) every step.
    With ``phi > 0`` σ and D̂ - D converge to a band set by φ (``docs/reading.md``,
    item 8).

    Parameters
    ----------
    sigma, F : float or ndarray
        σ and F(x), per channel.
    k, lam, tau : float or ndarray
        The gains K, Λ, Γ.
    p, q : int or float
        The odd exponent p0/q0.
    phi : float
        Boundary layer of the sign (:func:`switch`).

    Returns
    -------
    float or ndarray
    """
    s = switch(sigma, phi)
    return -k * sigma - lam * s - tau * odd_power(sigma, p, q) - np.abs(F) * s


@njit(**COMPILE, inline="always")
def observer_state_derivative(injection, Gu):
    """TSMDO state equation (10): ż = injection(σ) + G(x) u.

    Parameters
    ----------
    injection, Gu : float or ndarray
        :func:`observer_injection` and G(x) u.

    Returns
    -------
    float or ndarray
        ż.
    """
    return injection + Gu


@njit(**COMPILE, inline="always")
def observer_estimate(injection, F):
    """TSMDO disturbance estimate (11): D̂ = injection(σ) - F(x).

    Parameters
    ----------
    injection, F : float or ndarray
        :func:`observer_injection` and F(x).

    Returns
    -------
    float or ndarray
        D̂.
    """
    return injection - F


@njit(**COMPILE, inline="always")
def auxiliary_damping(xi, gnorm, m, w, theta, p, q, phi):
    """Term shared by (16) and (21): M ξ + W ξ^(p1/q1) + θ g sign(ξ), g_i = ‖g_i(x)‖.

    The finite-time convergence of ξ in the proof of (18) needs the switching
    term to dominate the deficit, θ ‖g_i‖ >= |g_i Δu|, i.e. θ of at least |Δu|
    in the units of u (rad/s in the slow loop, N·m in the fast loop).  The
    `tuned` θ = 0.5 (slow) and 50 (fast, against deficits of up to MN·m) do not
    meet it while a loop saturates: ξ then follows the deficit, and converges
    to 0 (in finite time, with ``phi = 0``) only after the saturation ends
    (``docs/reading.md``, item 8).

    Parameters
    ----------
    xi : float or ndarray
        ξ.
    gnorm : float or ndarray
        ‖g_i(x)‖ (:func:`row_norms`).
    m, w, theta : float or ndarray
        The gains M, W, θ.
    p, q : int or float
        The odd exponent p1/q1.
    phi : float
        Boundary layer of the sign (:func:`switch`).

    Returns
    -------
    float or ndarray
    """
    return m * xi + w * odd_power(xi, p, q) + theta * gnorm * switch(xi, phi)


@njit(**COMPILE, inline="always")
def auxiliary_derivative(damping, G_delta_u):
    """Auxiliary system (16): ξ̇ = -(M ξ + W ξ^(p1/q1) + θ g sign(ξ)) + G(x) Δu.

    Parameters
    ----------
    damping, G_delta_u : float or ndarray
        :func:`auxiliary_damping` and G(x) Δu.

    Returns
    -------
    float or ndarray
        ξ̇.
    """
    return -damping + G_delta_u


@njit(**COMPILE, inline="always")
def sliding_variable(z, yd, xi):
    """Sliding variable (19): s = z - y_d - ξ.

    Parameters
    ----------
    z, yd, xi : float or ndarray
        The observer state, the command and ξ.

    Returns
    -------
    float or ndarray
        s.
    """
    return z - yd - xi


@njit(**COMPILE, inline="always")
def equivalent_law_sum(F, dyd, dhat, damping, s, b):
    """The part of the sum in the TSM law (21) that every law of nsvctl shares:
    F(x) - ẏ_d + D̂ + (M ξ + W ξ^(p1/q1) + θ g sign(ξ)) + B s.

    Parameters
    ----------
    F, dyd, dhat, damping, s : float or ndarray
        F(x), ẏ_d, D̂, :func:`auxiliary_damping` and s.
    b : float or ndarray
        The gain B.

    Returns
    -------
    float or ndarray
    """
    return F - dyd + dhat + damping + b * s


@njit(**COMPILE, inline="always")
def tsm_law_sum(F, dyd, dhat, damping, s, b, l, p, q):
    """The sum that G⁻¹(x) multiplies in the TSM law (21):
    :func:`equivalent_law_sum` + L s^(p2/q2).

    Parameters
    ----------
    F, dyd, dhat, damping, s, b
        As in :func:`equivalent_law_sum`.
    l : float or ndarray
        The gain L.
    p, q : int or float
        The odd exponent p2/q2.

    Returns
    -------
    float or ndarray
    """
    return equivalent_law_sum(F, dyd, dhat, damping, s, b) + l * odd_power(s, p, q)


@njit(**COMPILE, inline="always")
def super_twisting_law_sum(F, dyd, dhat, damping, s, w, b, k1, phi):
    """The sum that G⁻¹(x) multiplies in the super-twisting variant of the TSM law (21):
    :func:`equivalent_law_sum` + k₁ |s|^(1/2) sign(s) - w.

    v = -G⁻¹(x) (this sum) makes the sliding dynamics ṡ = -B s - k₁ |s|^(1/2) sign(s) + w
    + ρ, with ẇ = -k₂ sign(s) (:func:`super_twisting_integral_derivative`) and
    ρ = D̂_raw - D̂ what the filtered estimate leaves of the observer's raw one (11).
    Without B s this is the super-twisting algorithm u = -λ |s|^(1/2) sign(s) + u₁,
    u̇₁ = -α sign(s) of Levant ("Sliding order and sliding accuracy in sliding mode
    control", Int. J. Control 58(6), 1993), λ = k₁, α = k₂.  nsvctl adds the linear
    term B s of (21) to the proportional part only: the generalized super-twisting
    algorithm of Moreno and Osorio ("A Lyapunov approach to second-order sliding mode
    controllers and observers", IEEE CDC 2008) adds a linear term to both parts (its
    integral is driven by ½ sign(s) + (3/2) k₃ |s|^(1/2) sign(s) + k₃² s), which nsvctl
    leaves out, so neither proof covers this law as it stands.  The discontinuity sits
    in ẇ, so v is continuous in s.  sign() is :func:`switch` (boundary layer ``phi``):
    s → 0 in finite time only with ``phi = 0`` and k₁, k₂ matched to the bound C of
    |ρ̇| (:class:`nsvctl.blocks.params.LawGains`, ``docs/reading.md`` item 8).

    Parameters
    ----------
    F, dyd, dhat, damping, s, b
        As in :func:`equivalent_law_sum`.
    w : float or ndarray
        The integral state.
    k1 : float or ndarray
        The gain k₁.
    phi : float
        Boundary layer of the sign (:func:`switch`).

    Returns
    -------
    float or ndarray
    """
    return (
        equivalent_law_sum(F, dyd, dhat, damping, s, b)
        + k1 * np.sqrt(np.abs(s)) * switch(s, phi)
        - w
    )


@njit(**COMPILE, inline="always")
def super_twisting_integral_derivative(s, k2, phi):
    """The integral state of the super-twisting law (Levant 1993): ẇ = -k₂ sign(s),
    sign() being :func:`switch` (boundary layer ``phi``).

    Parameters
    ----------
    s : float or ndarray
        The sliding variable.
    k2 : float or ndarray
        The gain k₂.
    phi : float
        Boundary layer of the sign.

    Returns
    -------
    float or ndarray
        ẇ.
    """
    return -k2 * switch(s, phi)


@njit(**COMPILE, inline="always")
def first_order_filter_derivative(u, y, tau):
    """First-order lag ẏ = (u - y)/τ: the D̂ low-pass filter of Remark 2 and the
    command filter for ω_d (``docs/reading.md``, item 3).

    Parameters
    ----------
    u, y : float or ndarray
        Input and output of the lag.
    tau : float
        Time constant (s).

    Returns
    -------
    float or ndarray
        ẏ.
    """
    return (u - y) / tau


# ---------------------------------------------------------------- matrix kernels


@njit(**COMPILE, inline="always")
def _dot(a, b):
    total = 0.0
    for j in range(a.size):
        total += a[j] * b[j]
    return total


@njit(**COMPILE, inline="always")
def matvec(A, u, out=None):
    """The product A u of a small matrix and a vector (``out`` must not be ``u``).

    Parameters
    ----------
    A : ndarray (m, n)
    u : ndarray (n,)
    out : ndarray (m,), optional
        Where A u is written.

    Returns
    -------
    ndarray (m,)
        ``out`` if given, else a new array.
    """
    if out is None:
        out = np.empty(A.shape[0])
    for i in range(A.shape[0]):
        out[i] = _dot(A[i], u)
    return out


@njit(**COMPILE, inline="always")
def row_norms(G, out=None):
    """Diagonal of g in (16): the Euclidean norm ‖g_i(x)‖ of each row of G(x).

    Parameters
    ----------
    G : ndarray (n, n)
    out : ndarray (n,), optional
        Where the norms are written.

    Returns
    -------
    ndarray (n,)
        ``out`` if given, else a new array.
    """
    if out is None:
        out = np.empty(G.shape[0])
    for i in range(G.shape[0]):
        out[i] = np.sqrt(_dot(G[i], G[i]))
    return out


@njit(**COMPILE)  # not inlined: a compiled try/except catches what it raises
def linear_solve(A, b, out=None, work=None):
    """Solution x of A x = b for a small square A: Gaussian elimination with
    partial pivoting (the algorithm of LAPACK's ``gesv``), inline.

    Parameters
    ----------
    A : ndarray (n, n)
    b : ndarray (n,)
    out : ndarray (n,), optional
        Written with x (may be ``b``).
    work : ndarray (n, n), optional
        Scratch for the factorization (may be ``A``, which is then destroyed).

    Returns
    -------
    ndarray (n,)
        x: ``out`` if given, else a new array.

    Raises
    ------
    ValueError
        If A is not square or b does not fit it.
    numpy.linalg.LinAlgError
        If A or b has a non-finite entry (as numpy's ``solve`` under numba),
        or a pivot is exactly zero (A singular).
    """
    n = A.shape[0]
    if A.shape[1] != n or b.size != n:
        raise ValueError("linear_solve: A must be square (n, n) and b of size n")
    if out is None:
        out = np.empty(n)
    if work is None:
        work = np.empty((n, n))
    for i in range(n):
        out[i] = b[i]
        for j in range(n):
            work[i, j] = A[i, j]
            if not np.isfinite(A[i, j]):
                raise np.linalg.LinAlgError("linear_solve: the matrix has a non-finite entry")
        if not np.isfinite(b[i]):
            raise np.linalg.LinAlgError("linear_solve: the right-hand side has a non-finite entry")
    for k in range(n):
        pivot = k
        for i in range(k + 1, n):
            if abs(work[i, k]) > abs(work[pivot, k]):
                pivot = i
        if work[pivot, k] == 0.0:
            raise np.linalg.LinAlgError("linear_solve: the matrix is singular")
        if pivot != k:
            for j in range(k, n):
                work[k, j], work[pivot, j] = work[pivot, j], work[k, j]
            out[k], out[pivot] = out[pivot], out[k]
        reciprocal = 1.0 / work[k, k]  # as LAPACK's getf2 scales the column
        for i in range(k + 1, n):
            factor = work[i, k] * reciprocal
            for j in range(k + 1, n):
                work[i, j] -= factor * work[k, j]
            out[i] -= factor * out[k]
    for i in range(n - 1, -1, -1):
        total = out[i]
        for j in range(i + 1, n):
            total -= work[i, j] * out[j]
        out[i] = total / work[i, i]
    return out


@njit(**COMPILE, inline="always")
def tsm_control(G, law_sum, out=None, work=None):
    """TSM law (21): v = -G⁻¹(x) (:func:`tsm_law_sum`).

    ``out`` (n,) and ``work`` (n, n) as in :func:`linear_solve`.

    Parameters
    ----------
    G : ndarray (n, n)
        G(x).
    law_sum : ndarray (n,)
        :func:`tsm_law_sum` (or another law's sum).
    out, work : ndarray, optional
        As in :func:`linear_solve`.

    Returns
    -------
    ndarray (n,)
        v.
    """
    v = linear_solve(G, law_sum, out, work)
    for i in range(v.size):
        v[i] = -v[i]
    return v


@njit(**COMPILE, inline="always")
def sinusoid_value(t, offset, amplitude, frequency, phase, out=None):
    """The signal y_i(t) = offset_i + Σ_j A_ij sin(w_ij t + φ_ij) of every channel i.

    ``amplitude``, ``frequency`` and ``phase`` are (n, m) arrays (m terms per
    channel); used for the commands and the disturbances (40)-(41) of §5.
    Terms with A_ij = 0 are skipped.  Written into ``out`` (n,) if given.

    Parameters
    ----------
    t : float
        Time (s).
    offset : ndarray (n,)
    amplitude, frequency, phase : ndarray (n, m)
        A_ij, w_ij (rad/s), φ_ij (rad).
    out : ndarray (n,), optional

    Returns
    -------
    ndarray (n,)
        ``out`` if given, else a new array.
    """
    n, m = amplitude.shape
    if out is None:
        out = np.empty(n)
    for i in range(n):
        y = offset[i]
        for j in range(m):
            if amplitude[i, j] != 0.0:
                y += amplitude[i, j] * np.sin(frequency[i, j] * t + phase[i, j])
        out[i] = y
    return out


@njit(**COMPILE, inline="always")
def sinusoid_rate(t, offset, amplitude, frequency, phase, out=None):
    """Time derivative of :func:`sinusoid_value`: Σ_j A_ij w_ij cos(w_ij t + φ_ij).

    Parameters
    ----------
    t, offset, amplitude, frequency, phase, out
        As in :func:`sinusoid_value`.

    Returns
    -------
    ndarray (n,)
        ``out`` if given, else a new array.
    """
    n, m = amplitude.shape
    if out is None:
        out = np.empty(n)
    for i in range(n):
        dy = 0.0
        for j in range(m):
            if amplitude[i, j] != 0.0:
                dy += amplitude[i, j] * frequency[i, j] * np.cos(frequency[i, j] * t + phase[i, j])
        out[i] = dy
    return out
