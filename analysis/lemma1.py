"""Lemma 1 derived again, and the gain → (α, λ, γ) mapping of the paper's proofs.

Lemma 1 (eqs. (4)-(5)) turns a differential inequality V̇ + αV + λV^γ ≤ 0 into
a settling time.  The proofs of Theorems 1 and 2 ((13)-(14), (17)-(18),
(22)-(27)) map the gains of the TSM disturbance observer, of the auxiliary
system and of the TSM law to such (α, λ, γ).  Several printed steps do not
follow as printed; every constant here is derived again (see the docstrings),
and the tests check each derivation numerically.

* :func:`settling_time`, :func:`envelope`: Lemma 1 with the corrected factor
  1/(α(1-γ)) (the printed (5) has 1/(α(1+γ))) and its comparison solution.
* :class:`Lemma1Constants`, :class:`BlockConstants`, :class:`LoopConstants`,
  :func:`loop_constants`, :func:`whole_loop_constants`: the mapping as data.

Checking simulations against these bounds lives in :mod:`nsvctl.analysis.bounds`.
"""

from dataclasses import dataclass

import numpy as np
from scipy.special import exprel

from nsvctl.blocks.params import AuxiliaryGains, LawGains, LoopGains, ObserverGains
from nsvctl.validate import check_finite, check_nonnegative

__all__ = [
    "settling_time",
    "envelope",
    "Lemma1Constants",
    "BlockConstants",
    "LoopConstants",
    "observer_constants",
    "auxiliary_constants",
    "sliding_constants",
    "loop_constants",
    "whole_loop_constants",
]


# ---------------------------------------------------------------------------
# Lemma 1
# ---------------------------------------------------------------------------


def _check_lemma_constants(alpha, lam, gamma):
    check_nonnegative("alpha", alpha)
    check_nonnegative("lam", lam)
    check_finite("gamma", gamma)
    if not 0.0 < float(gamma) < 1.0:
        raise ValueError(f"gamma={gamma!r}: must satisfy 0 < gamma < 1")


def _time_to_zero(alpha, lam, gamma, V):
    """T(V) = V^(1-γ)/(λ(1-γ)) · ln(1+x)/x, x = αV^(1-γ)/λ, for arrays V ≥ 0 (no checks)."""
    W = np.asarray(V, dtype=float) ** (1.0 - gamma)
    if lam == 0.0:
        return np.where(W > 0.0, np.inf, 0.0)
    x = alpha * W / lam
    safe = np.where(x > 0.0, x, 1.0)
    ratio = np.where(x > 0.0, np.log1p(safe) / safe, 1.0)
    return W / (lam * (1.0 - gamma)) * ratio


def settling_time(alpha, lam, gamma, V0, t0=0.0):
    """Settling-time bound of Lemma 1 for V̇ + αV + λV^γ ≤ 0 (eq. (4)).

    .. math:: t_s \\le t_0 + \\frac{1}{\\alpha(1-\\gamma)}
              \\ln\\frac{\\alpha V_0^{1-\\gamma} + \\lambda}{\\lambda}

    The printed (5) has 1/(α(1+γ)): a misprint (the tests show that the exact
    comparison system takes longer than the printed value).

    Derivation.  Let W = V^(1-γ).  Where V > 0,
    Ẇ = (1-γ) V^(-γ) V̇ ≤ (1-γ) V^(-γ) (-αV - λV^γ) = -(1-γ)(αW + λ).
    The comparison equation Ẇ = -(1-γ)(αW + λ) is linear:
    αW(t) + λ = (αW0 + λ) e^(-α(1-γ)(t-t0)), which reaches W = 0 when
    e^(α(1-γ)(t-t0)) = (αW0 + λ)/λ, i.e. at the time above.  By comparison
    W(t), hence V(t), reaches zero no later; V ≥ 0 with V̇ ≤ 0 at V = 0 then
    keeps V = 0.  Limits: α → 0 gives the pure power law
    t_s = t0 + V0^(1-γ)/(λ(1-γ)) (ln(1+x)/x → 1); λ → 0 leaves only
    V̇ ≤ -αV, exponential decay with no finite time (returns ``inf``).

    Parameters
    ----------
    alpha : float
        α ≥ 0 (0 = the pure power law).
    lam : float
        λ ≥ 0 (0 = no finite-time term: ``inf``).
    gamma : float
        Exponent, 0 < γ < 1.
    V0 : float
        V(t0) ≥ 0.
    t0 : float
        Time from which (4) holds.

    Returns
    -------
    float
        The bound t_s (absolute time; t0 when V0 = 0).

    Raises
    ------
    ValueError
        Naming the parameter, its value and the rule it breaks.

    Examples
    --------
    >>> round(settling_time(alpha=4.0, lam=0.5 * 2 ** (7 / 9), gamma=7 / 9, V0=0.0238), 3)
    1.248
    >>> settling_time(alpha=1.0, lam=0.0, gamma=0.5, V0=1.0)
    inf
    """
    _check_lemma_constants(alpha, lam, gamma)
    check_nonnegative("V0", V0)
    check_finite("t0", t0)
    return float(t0) + float(_time_to_zero(float(alpha), float(lam), float(gamma), float(V0)))


def envelope(t, alpha, lam, gamma, V0, t0=0.0):
    """The comparison solution of Lemma 1: V̇ = -αV - λV^γ, V(t0) = V0, in closed form.

    With W = V^(1-γ) and a = α(1-γ) (see :func:`settling_time`),

    .. math:: W(t) = W_0 e^{-a\\tau} - \\lambda(1-\\gamma)\\,\\tau\\,
              \\frac{e^{-a\\tau} - 1}{-a\\tau}, \\qquad \\tau = t - t_0,

    V = max(W, 0)^(1/(1-γ)).  The fraction ((e^x - 1)/x, scipy's ``exprel``)
    makes the same formula exact at α = 0 (W = W0 - λ(1-γ)τ) and stable for
    small α.  Any V with V̇ + αV + λV^γ ≤ 0 stays below this curve.

    Parameters
    ----------
    t : array_like
        Times ≥ t0.
    alpha, lam, gamma, V0, t0 : float
        As in :func:`settling_time`.

    Returns
    -------
    ndarray
        V̄(t), zero from the settling time on.

    Examples
    --------
    >>> round(float(envelope(1.0, alpha=1.0, lam=0.0, gamma=0.5, V0=2.0)), 6)  # 2 e^-1
    0.735759
    """
    _check_lemma_constants(alpha, lam, gamma)
    check_nonnegative("V0", V0)
    check_finite("t0", t0)
    t = np.asarray(t, dtype=float)
    if t.size and not np.all(t >= t0):
        raise ValueError(f"t: must be >= t0={t0!r} (min t = {np.min(t)!r})")
    g1 = 1.0 - float(gamma)
    tau = t - float(t0)
    decay = -float(alpha) * g1 * tau
    W = float(V0) ** g1 * np.exp(decay) - float(lam) * g1 * tau * exprel(decay)
    return np.maximum(W, 0.0) ** (1.0 / g1)


@dataclass(frozen=True)
class Lemma1Constants:
    """The constants of one inequality V̇ + αV + λV^γ ≤ 0 (Lemma 1, eq. (4)).

    Parameters
    ----------
    alpha : float
        Linear rate α ≥ 0.
    lam : float
        Finite-time gain λ ≥ 0.
    gamma : float
        Exponent 0 < γ < 1.
    """

    alpha: float
    lam: float
    gamma: float

    def __post_init__(self):
        _check_lemma_constants(self.alpha, self.lam, self.gamma)
        for name in ("alpha", "lam", "gamma"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def settling_time(self, V0, t0=0.0):
        """Bound t_s from V(t0) = V0, see :func:`settling_time`."""
        return settling_time(self.alpha, self.lam, self.gamma, V0, t0)

    def envelope(self, t, V0, t0=0.0):
        """Comparison solution from V(t0) = V0, see :func:`envelope`."""
        return envelope(t, self.alpha, self.lam, self.gamma, V0, t0)

    def time_to_zero(self, V):
        """T(V): the bound's remaining time from the values V (array, ≥ 0)."""
        return _time_to_zero(self.alpha, self.lam, self.gamma, V)


# ---------------------------------------------------------------------------
# Gains → (α, λ, γ)
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class BlockConstants:
    """Lemma-1 constants of one block of a TSM loop, per channel and for the vector.

    Every block has the form x_i ẋ_i ≤ -a_i x_i² - b_i |x_i|^((p+q)/q) under its
    condition.  With V_i = x_i²/2: x_i² = 2V_i and |x_i|^((p+q)/q) = (2V_i)^γ,
    so V̇_i ≤ -2a_i V_i - 2^γ b_i V_i^γ, γ = (p+q)/(2q) (0 < γ < 1 as p < q):
    α_i = 2a_i, λ_i = 2^γ b_i.  For the vector V = Σ V_i, with a = min a_i,
    b = min b_i and Σ V_i^γ ≥ (Σ V_i)^γ (the power 0 < γ < 1 is subadditive):
    V̇ ≤ -2aV - 2^γ b V^γ.

    Attributes
    ----------
    block : str
        ``"observer"``, ``"auxiliary"`` or ``"sliding"``.
    variable : str
        The block variable x: ``"sigma"`` (9), ``"xi"`` (16) or ``"s"`` (19).
    lyapunov : str
        The Lyapunov function, with its equation number.
    condition : str
        What the inequality needs along the run (and its source).
    channels : tuple of Lemma1Constants
        Per channel, V_i = x_i²/2.
    vector : Lemma1Constants
        For V = xᵀx/2 (min gains).
    """

    block: str
    variable: str
    lyapunov: str
    condition: str
    channels: tuple
    vector: Lemma1Constants


def _quadratic_block(gains, cls, linear, power, n, block, variable, lyapunov, condition):
    """α_i = 2 a_i, λ_i = 2^γ b_i, γ = (p+q)/(2q) for the gains named ``linear`` (a) and ``power`` (b)."""
    if not isinstance(gains, cls):
        raise ValueError(f"gains={gains!r}: must be a {cls.__name__}")
    a, b = gains.vector(linear, n), gains.vector(power, n)
    gamma = (gains.p + gains.q) / (2 * gains.q)
    channels = tuple(Lemma1Constants(2 * ai, 2**gamma * bi, gamma) for ai, bi in zip(a, b))
    return BlockConstants(
        block,
        variable,
        lyapunov,
        condition,
        channels,
        Lemma1Constants(2 * min(a), 2**gamma * min(b), gamma),
    )


def observer_constants(gains, n):
    """TSMDO (9)-(12), Theorem 1: V_o = σᵀσ/2 (13); α_i = 2k_i, λ_i = 2^γ τ_i, γ = (p0+q0)/(2q0).

    From (12), σ_i σ̇_i = -k_i σ_i² - λ_i|σ_i| - τ_i|σ_i|^((p0+q0)/q0)
    - |F_i||σ_i| - σ_i F_i - σ_i D_i.  Since -|F_i||σ_i| - σ_i F_i ≤ 0 and,
    under Assumption 2 (λ_i > |D_i|), -λ_i|σ_i| - σ_i D_i ≤ 0:
    σ_i σ̇_i ≤ -k_i σ_i² - τ_i|σ_i|^((p0+q0)/q0).  The printed (14) has k_i²:
    a misprint (the cross term is k_i σ_i², linear in k_i).  The dropped term
    -(λ_i - |D_i|)|σ_i| makes the bound conservative.

    Parameters
    ----------
    gains : ObserverGains
    n : int
        Number of channels.

    Returns
    -------
    BlockConstants
    """
    return _quadratic_block(
        gains,
        ObserverGains,
        "K",
        "Gamma",
        n,
        "observer",
        "sigma",
        "V_o = σᵀσ/2 (13)",
        "λ_i > |D_i| (Assumption 2)",
    )


def auxiliary_constants(gains, n):
    """Auxiliary system (16): V_a = ξᵀξ/2 (17); α_i = 2m_i, λ_i = 2^γ w_i, γ = (p1+q1)/(2q1).

    From (16), ξ_i ξ̇_i = -m_i ξ_i² - w_i|ξ_i|^((p1+q1)/q1) - θ_i‖g_i‖|ξ_i|
    + ξ_i g_i·Δu, g_i the i-th row of G(x).  By Cauchy-Schwarz
    |g_i·Δu| ≤ ‖g_i‖₂‖Δu‖₂, and g = diag(‖g_i‖₂) uses Euclidean row norms
    (:func:`nsvctl.blocks.kernels.row_norms`), so the norm of Assumption 3 must be the
    Euclidean one: ‖Δu‖₂ ≤ θ gives θ‖g_i‖|ξ_i| ≥ |ξ_i||g_i·Δu| for every i.
    (With the ∞-norm, ‖Δu‖_∞ ≤ θ does not suffice: the tests give a
    counterexample.)  What each channel needs is the weaker
    |g_i·Δu| ≤ θ_i‖g_i‖₂; then ξ_i ξ̇_i ≤ -m_i ξ_i² - w_i|ξ_i|^((p1+q1)/q1).
    The printed (18) has m_i²: a misprint.

    Parameters
    ----------
    gains : AuxiliaryGains
    n : int
        Number of channels.

    Returns
    -------
    BlockConstants
    """
    return _quadratic_block(
        gains,
        AuxiliaryGains,
        "M",
        "W",
        n,
        "auxiliary",
        "xi",
        "V_a = ξᵀξ/2 (17)",
        "|g_i·Δu| ≤ θ_i‖g_i‖₂ (implied by ‖Δu‖₂ ≤ θ, Assumption 3)",
    )


def sliding_constants(gains, n):
    """Sliding variable (19) under the law (21): V_c = sᵀs/2 (24); α_i = 2b_i, λ_i = 2^γ l_i.

    γ = (p2+q2)/(2q2), as in (25).  Derivation of (22)-(23), again: with
    s = z - y_d - ξ (19), ż = D̂_obs + F + G u_m from (10)-(11) (D̂_obs the
    observer's own estimate (11), u_m the input the observer is fed) and ξ̇
    from (16) with its Δu_a,

        ṡ = F + G u_m + D̂_obs - ẏ_d + Mξ + Wξ^(p1/q1) + θ g sign ξ - G Δu_a.

    The law (21) with the estimate D̂_law it is given makes G v = -(F - ẏ_d
    + D̂_law + Mξ + Wξ^(p1/q1) + θ g sign ξ + Bs + Ls^(p2/q2)), so

        ṡ = -Bs - Ls^(p2/q2) + (D̂_obs - D̂_law) + G (u_m - v - Δu_a).

    The paper's step (22) → (23) (D̃ = -σ̇, (15)) is the case D̂_law = D̂_obs
    and Δu_a = u_m - v: it is exact, for any σ, only when the law uses the
    *unfiltered* D̂ and the auxiliary system sees the true u - v.  A D̂ filter
    (Remark 2) adds D̂_raw - D̂_filtered, which switches with ±(λ_i + |F_i|).
    In the NSV slow loop u_m = ω (measured) and v = v_ω: the ``"measured"``
    reading Δω = ω - v_ω makes the last term vanish; the default
    ``"saturation"`` reading Δω = sat(v_ω) - v_ω leaves
    ṡ_s = -B_s s_s - L_s s_s^(p/q) + G_s(Ω)(ω - sat(v_ω)) (+ the filter term),
    so (23), and with it every finite-time bound on s_s, fails: s_s only
    stays in a neighbourhood set by ω - sat(v_ω).  In the fast loop and in
    :func:`nsvctl.tsm_loop` the applied u is sat(v) and both readings give
    Δu = sat(v) - v: only the filter term can remain.
    Under (23), s_i ṡ_i = -b_i s_i² - l_i|s_i|^((p2+q2)/q2).

    Parameters
    ----------
    gains : LawGains
    n : int
        Number of channels.

    Returns
    -------
    BlockConstants
    """
    return _quadratic_block(
        gains,
        LawGains,
        "B",
        "L",
        n,
        "sliding",
        "s",
        "V_c = sᵀs/2 (24)",
        "(23) exact: unfiltered D̂ and Δu = u - v (22)-(23)",
    )


def whole_loop_constants(blocks, V0):
    """Constants of V = V_o + V_a + V_c (26), re-derived from the blocks' vector constants.

    Each block j gives V̇_j ≤ -α_j V_j - λ_j V_j^γj, so with α = min α_j,
    V̇ ≤ -αV - Σ λ_j V_j^γj.  What holds for the sum:

    * all γ_j equal (γ): Σ λ_j V_j^γ ≥ min λ_j Σ V_j^γ ≥ min λ_j V^γ, so
      V̇ ≤ -αV - (min λ_j)V^γ everywhere; this is (27) with
      δ1 = min(k, m, b) (printed ``r``) and δ2 = min(τ, w, l).
    * different γ_j: (27) takes the *smallest* exponent, which does not follow
      (near V = 0, V^γmin ≫ V^γj for the larger γj; the tests give a
      counterexample).  What holds: take γ = max γ_j.  Since V̇ ≤ 0, every
      V_j(t) ≤ V(t) ≤ V0 = V(t0), and for V_j ≤ V0,
      V_j^γj = V_j^γ V_j^(γj-γ) ≥ V0^(γj-γ) V_j^γ, so
      V̇ ≤ -αV - λV^γ with λ = min_j λ_j V0^(γj-γ) (for V0 ≤ 1 this is at
      least min λ_j).

    Note that each block obeys its own inequality ((23) does not need σ → 0),
    so the whole loop settles no later than the slowest block; the combined
    bound is weaker than that.

    Parameters
    ----------
    blocks : sequence of Lemma1Constants
        One per block (their ``vector`` constants).
    V0 : float
        V(t0) of the sum (only used for different exponents).

    Returns
    -------
    Lemma1Constants
    """
    blocks = list(blocks)
    if not blocks or not all(isinstance(b, Lemma1Constants) for b in blocks):
        raise ValueError(f"blocks={blocks!r}: must be a non-empty sequence of Lemma1Constants")
    check_nonnegative("V0", V0)
    alpha = min(b.alpha for b in blocks)
    gamma = max(b.gamma for b in blocks)
    if V0 == 0.0 or all(b.gamma == gamma for b in blocks):
        lam = min(b.lam for b in blocks if b.gamma == gamma)
    else:
        lam = min(b.lam * float(V0) ** (b.gamma - gamma) for b in blocks)
    return Lemma1Constants(alpha, lam, gamma)


@dataclass(frozen=True)
class LoopConstants:
    """The three blocks of one TSM loop of §3 (Theorems 1-2).

    Attributes
    ----------
    observer, auxiliary, sliding : BlockConstants
        From :func:`observer_constants` (13)-(14), :func:`auxiliary_constants`
        (17)-(18) and :func:`sliding_constants` (24)-(25).
    """

    observer: BlockConstants
    auxiliary: BlockConstants
    sliding: BlockConstants

    @property
    def blocks(self):
        """(observer, auxiliary, sliding)."""
        return (self.observer, self.auxiliary, self.sliding)

    def whole(self, V0):
        """Constants of V_o + V_a + V_c (26)-(27) from V(t0) = V0, see :func:`whole_loop_constants`."""
        return whole_loop_constants([b.vector for b in self.blocks], V0)


def loop_constants(gains, n):
    """Lemma-1 constants of every block of a TSM loop with ``gains`` and ``n`` channels.

    Parameters
    ----------
    gains : LoopGains
    n : int

    Returns
    -------
    LoopConstants

    Examples
    --------
    >>> import nsvctl
    >>> c = loop_constants(nsvctl.LoopGains(), 3)
    >>> c.observer.vector.alpha, round(c.sliding.channels[0].gamma, 4)
    (40.0, 0.7778)
    """
    if not isinstance(gains, LoopGains):
        raise ValueError(f"gains={gains!r}: must be a LoopGains")
    return LoopConstants(
        observer_constants(gains.observer, n),
        auxiliary_constants(gains.auxiliary, n),
        sliding_constants(gains.law, n),
    )
