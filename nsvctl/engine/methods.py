"""The fixed-step integrators: one explicit Runge–Kutta table read by every path.

Each entry of :data:`TABLE` is a :class:`Method`: its Butcher tableau (``a``,
``c`` and the weights ``b = weights / denominator``), its order and what the
step checks need (its stability polynomial and the reach of its stability
region on the negative real axis).  The compiled runners
(``loop_template.py``), python-control's fixed-step path and the
`scipy.integrate.OdeSolver` classes of :mod:`nsvctl.engine.simulate`, the
blocks' ``max_step`` checks and the command line's ``--method`` choices all
read this table; a new explicit method is one entry.

One step of a method with stages ``i = 0 .. s-1`` (``u`` held over the step)::

    k_i    = f(t + c_i dt, x + Σ_{j<i, a_ij ≠ 0} (dt a_ij) k_j, u)   (summed in order of j)
    x_next = x + (dt / denominator) (Σ_{b_j ≠ 0} weights_j k_j)

Every path evaluates it in exactly this order, so that they agree to the last
bit; with integer weights over a common denominator this is bit for bit the
textbook form of Euler (``x + dt k_0``) and RK4 (``x + dt/6 (k_0 + 2 k_1 + 2 k_2
+ k_3)``).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["Method", "TABLE", "METHODS", "DEFAULT_METHOD", "method", "max_stable_step"]


@dataclass(frozen=True)
class Method:
    """An explicit Runge–Kutta method with a fixed step.

    Attributes
    ----------
    name : str
    order : int
        Order of accuracy (global error ∝ dt**order on a smooth ODE).
    a : tuple of tuple of float
        Strictly lower-triangular stage matrix, row ``i`` of length ``i``.
    c : tuple of float
        Stage times as fractions of the step.
    weights : tuple of float
        Integer-valued weights of the stages; ``b = weights / denominator``.
    denominator : float
    title : str
        What the method is, in words.
    solver : str
        The name of its `scipy.integrate.OdeSolver` class
        (:data:`nsvctl.engine.simulate.SOLVERS`).
    """

    name: str
    order: int
    a: tuple
    c: tuple
    weights: tuple
    denominator: float
    title: str
    solver: str

    def __post_init__(self):
        s = len(self.weights)
        if len(self.a) != s or len(self.c) != s or any(len(r) != i for i, r in enumerate(self.a)):
            raise ValueError(
                f"method {self.name!r}: a must be strictly lower triangular "
                f"with {s} rows, c and weights of length {s}"
            )

    @property
    def stages(self):
        """Number of right-hand side evaluations per step."""
        return len(self.weights)

    @cached_property
    def scheme(self):
        """``(A, c, weights, denominator)`` as the compiled runners take them: ``A`` the full
        (stages, stages) matrix, the others float arrays and a float."""
        A = np.zeros((self.stages, self.stages))
        for i, row in enumerate(self.a):
            A[i, :i] = row
        return (
            A,
            np.array(self.c, dtype=float),
            np.array(self.weights, dtype=float),
            float(self.denominator),
        )

    def step(self, f, t, x, dt):
        """One step ``x(t) -> x(t + dt)`` of ``dx/dt = f(t, x)`` on arrays, in the order of
        the compiled runners (python-control's path and the OdeSolver classes)."""
        A, c, weights, denominator = self.scheme
        k = []
        for i in range(self.stages):
            x_i = x
            for j in range(i):
                if A[i, j] != 0.0:
                    x_i = x_i + dt * A[i, j] * k[j]
            k.append(f(t + c[i] * dt if i else t, x_i))
        total = weights[0] * k[0]
        for j in range(1, self.stages):
            if weights[j] != 0.0:
                total = total + weights[j] * k[j]
        return x + dt / denominator * total

    def growth(self, z):
        """The stability polynomial R(z) = 1 + Σ_k z^k bᵀ A^(k-1) 1: one step multiplies
        the state of dx/dt = λx by R(λ dt)."""
        A, _, weights, denominator = self.scheme
        b = weights / denominator
        z = np.asarray(z, dtype=complex)
        total, v = np.ones_like(z), np.ones(self.stages)
        for k in range(1, self.stages + 1):
            total = total + z**k * (b @ v)
            v = A @ v
        return total

    @cached_property
    def real_axis_reach(self):
        """The largest r with |R(-x)| ≤ 1 for 0 < x < r: a real eigenvalue λ < 0 is
        integrated stably while dt |λ| < r (2 for Euler and Heun, 2.785 for RK4)."""
        return max_stable_step(self, [-1.0])


def max_stable_step(method, eigenvalues):
    """The largest fixed step of ``method`` at which every eigenvalue λ (Re λ < 0) of a
    linear system decays: |R(λ dt)| < 1, found by bisection on dt (relative
    precision 1e-15).

    Parameters
    ----------
    method : Method or str
    eigenvalues : array_like of complex

    Returns
    -------
    float
    """
    m = TABLE[method] if isinstance(method, str) else method
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    growth = lambda dt: np.max(np.abs(m.growth(lam * dt)))  # noqa: E731
    lo, hi = 0.0, 10.0 / np.max(np.abs(lam))
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if growth(mid) < 1.0 else (lo, mid)
    return float(lo)


#: The integrators, by name.
TABLE = {
    m.name: m
    for m in (
        Method(
            "euler",
            1,
            a=((),),
            c=(0.0,),
            weights=(1.0,),
            denominator=1.0,
            title="explicit Euler",
            solver="FixedStepEuler",
        ),
        Method(
            "heun",
            2,
            a=((), (1.0,)),
            c=(0.0, 1.0),
            weights=(1.0, 1.0),
            denominator=2.0,
            title="Heun's method (explicit trapezoid)",
            solver="FixedStepHeun",
        ),
        Method(
            "rk4",
            4,
            a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
            c=(0.0, 0.5, 0.5, 1.0),
            weights=(1.0, 2.0, 2.0, 1.0),
            denominator=6.0,
            title="classical Runge-Kutta",
            solver="FixedStepRK4",
        ),
    )
}

#: The names of the integrators (the choices of ``method`` everywhere).
METHODS = tuple(TABLE)

#: The integrator of every simulation unless told otherwise (nsvctl.simulate, Scenario, the CLI):
#: explicit Euler, because with sign() switching a higher order buys no accuracy and the tuned
#: gains were chosen with it.  Pass ``method="rk4"`` for smooth systems.
DEFAULT_METHOD = "euler"

#: Most stages of any method (the size of the runners' stage buffer).
MAX_STAGES = max(m.stages for m in TABLE.values())


def method(name):
    """The :class:`Method` called ``name``.

    Parameters
    ----------
    name : str
        ``"euler"``, ``"heun"`` or ``"rk4"``.

    Returns
    -------
    Method

    Raises
    ------
    ValueError
        An unknown name, with the known ones.
    """
    if name not in TABLE:
        raise ValueError(f"method={name!r}: must be one of {METHODS}")
    return TABLE[name]
