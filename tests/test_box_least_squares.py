"""The allocation's box-constrained least squares: the certified active-set answer against the
27-face enumeration it falls back to (nsvctl.vehicles.effectors.box_least_squares)."""

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from nsvctl.vehicles.effectors import (
    ACTIVE_SET_FACES,
    box_least_squares,
    _certified_face,
    _enumerate_faces,
    _normal_equations,
)

_ENTRY = st.floats(-3.0, 3.0, allow_subnormal=False)
_MAGNITUDE = st.sampled_from([1e-4, 1e-3, 1.0, 1e3, 2.5e3])


@st.composite
def _box_problems(draw):
    """Random box problems, many of them degenerate or badly scaled: A scaled as a whole and
    entry by entry (mixed magnitudes, 1e-4 beside 1e3), singular (a zero column, two equal
    columns, rank one, zero), x0 at a bound or outside the box, a zero-width box, a residual
    that some point inside the box cancels (a tie of every face through it)."""
    A = draw(arrays(float, (3, 3), elements=_ENTRY)) * draw(_MAGNITUDE)
    if draw(st.booleans()):
        A = A * draw(arrays(float, (3, 3), elements=_MAGNITUDE))
    kind = draw(st.sampled_from(["full", "zero column", "equal columns", "rank one", "zero"]))
    i, j = draw(st.integers(0, 2)), draw(st.integers(1, 2))
    if kind == "zero column":
        A[:, i] = 0.0
    elif kind == "equal columns":
        A[:, (i + j) % 3] = A[:, i]
    elif kind == "rank one":
        A = np.outer(A[:, 0], A[0])
    elif kind == "zero":
        A[:] = 0.0
    lower = -draw(arrays(float, 3, elements=st.floats(0.0, 2.0)))
    upper = draw(arrays(float, 3, elements=st.floats(0.0, 2.0)))
    x0 = np.array(
        [
            draw(
                st.sampled_from(
                    [
                        lower[k],
                        upper[k],
                        lower[k] - 0.5,
                        upper[k] + 0.5,
                        0.5 * (lower[k] + upper[k]),
                        0.3 * upper[k],
                    ]
                )
            )
            for k in range(3)
        ]
    )
    target = lower + draw(arrays(float, 3, elements=st.floats(0.0, 1.0))) * (upper - lower)
    r = draw(
        st.sampled_from(
            [
                draw(arrays(float, 3, elements=_ENTRY)) * draw(_MAGNITUDE),
                A @ (x0 - target),
                np.zeros(3),
            ]
        )
    )
    return A, r, x0, lower, upper


def _enumeration(A, r, x0, lower, upper):
    """The 27-face enumeration alone (the fallback of box_least_squares): (x, cost)."""
    work, out = np.zeros(36), np.empty(3)
    _normal_equations(A, r, work)
    cost = _enumerate_faces(A, r, x0, lower, upper, out, work)
    return out, cost


def _certified(A, r, x0, lower, upper):
    """The active-set path alone: (x, cost), cost -1.0 when no face was certified."""
    work, out = np.zeros(36), np.full(3, np.nan)
    _normal_equations(A, r, work)
    cost = _certified_face(A, r, x0, lower, upper, out, work)
    return out, cost


def _solution(A, r, x0, lower, upper):
    out = np.empty(3)
    cost = box_least_squares(A, r, x0, lower, upper, out, np.zeros(36))
    return out, cost


def _size(A, r, x0, lower, upper):
    """The problem's cost scale: ½‖A (x - x0) + r‖² <= size anywhere in the box."""
    return 1.0 + np.sum(r**2) + np.sum(A**2) * np.sum((np.abs(x0) + upper - lower) ** 2)


def _optimality_gap(A, r, x0, lower, upper, x):
    """An upper bound on ½‖A (x - x0) + r‖² - min over the box, from convexity: the largest
    decrease the linearisation at x promises over the box (the Frank-Wolfe gap); it is zero
    exactly at the Karush-Kuhn-Tucker points, and counts a variable a rounding error away
    from its bound by that error, not as free."""
    gradient = A.T @ (A @ (x - x0) + r)
    return float(np.sum(np.maximum(gradient * (x - lower), gradient * (x - upper))))


# A problem of the kind that reverted BVLS (commit 0c135f8; the example itself was not kept): an
# entry 1.2e-4 beside 1e3 and 2.5e3.  The minimum holds the first variable at its upper bound 0,
# its gradient -323 pointing out of the box; the face solve, pivoting on the large rows, leaves
# it 1.7e-13 below the bound.  The old test's KKT check counted it free there and failed, but
# BVLS's answer was the enumeration's, bit for bit; the optimality gap used here charges the
# 1.7e-13 times the gradient, a rounding error of the problem's scale.
_BVLS_COUNTEREXAMPLE = (
    np.array([[-1.0, -3e3, -3e3], [-1.2e-4, 2.5e3, 1e3], [-1.2e-4, -3e3, 1.0]]),
    np.array([1e3, -3.0, -3.0]),
    np.array([-0.5, -1.0, -0.75]),
    np.array([-0.5, -0.5, -2.0]),
    np.array([0.0, 2.0, 0.5]),
)


# Two problems that fall back although a face passes a looser test: a weak column (0.15 beside
# 3.8e6, equal to another) whose ridge-biased face a certificate on the ridged gradient
# (AᵀA + ρ I) d + Aᵀr accepted at 9 times the enumeration's cost; and a held variable that
# the solve's rounding (a pivot from a row 1e15 times larger) puts outside the box.
_WEAK_COLUMN = (
    np.array(
        [
            [1.19209290e-04, -3.83040174e06, 1.19209290e-04],
            [-1.53216069e-01, 6.06771830e05, -1.53216069e-01],
            [1.94000000e-03, -9.55114677e-01, 1.94000000e-03],
        ]
    ),
    np.array([1.91520087e06, -3.03386057e05, 4.79348675e-01]),
    np.array([0.63022704, -1.35620628, 0.35435044]),
    np.array([-1.26368398, -0.85620628, -0.3897895]),
    np.array([0.13022704, 1.21016278, 1.18116812]),
)
_HELD_OUTSIDE = (
    np.array(
        [
            [1.19060459e-03, -1.90575208e05, 4.39447260e-02],
            [2.77654224e-01, -4.44429764e07, 1.02481033e01],
            [0.0, 0.0, 0.0],
        ]
    ),
    np.array([113286.4632891, 26418901.27083867, 0.0]),
    np.array([-1.37009446, -0.23280984, 0.77191771]),
    np.array([-0.87009446, -0.93570057, -0.87242231]),
    np.array([1.0, 0.47008089, 0.77191771]),
)


# A problem whose minimum the enumeration misses (found by the test above): on the optimal face
# (x0 held at 0, x1 free, x2 held at 1) the solve, pivoting on the row 1e13 times larger, puts
# the held x0 at -7.5e-10, outside the feasibility test's 1e-12, so the face counts as
# infeasible and the enumeration returns x1 = 0, where the gradient is -6.25e6 (the minimum
# has x1 = 1.6e-7, a cost 0.5 lower out of 7.8e11).  No face is certified, so box_least_squares
# returns that same answer.
_ENUMERATION_MISSES = (
    np.array([[0.25, -5.0, -2.5e6], [0.0, 6.25e6, 0.0], [0.0, 0.0, 0.0]]),
    np.zeros(3),
    np.array([0.0, 0.0, 1.5]),
    np.zeros(3),
    np.ones(3),
)


@pytest.mark.slow
@settings(max_examples=600, deadline=None)
@given(_box_problems())
@example(_BVLS_COUNTEREXAMPLE)
@example(_WEAK_COLUMN)
@example(_HELD_OUTSIDE)
@example(_ENUMERATION_MISSES)
def test_box_least_squares_is_never_worse_than_the_enumeration(problem):
    """Inside the box, with a cost at most the 27-face enumeration's by the certificate's
    bound (a relative KKT_TOLERANCE of the scale; the test allows 1e-9); a certified answer
    at a Karush-Kuhn-Tucker point (its optimality gap a rounding error of the scale), an
    uncertified one the enumeration's, bit for bit (the enumeration is not always at a KKT
    point: see _ENUMERATION_MISSES); an A whose normal equations are singular even with the
    ridge (zero, or entries so small that AᵀA underflows) is refused as the enumeration
    refuses it."""
    A, r, x0, lower, upper = problem
    try:
        reference, reference_cost = _enumeration(A, r, x0, lower, upper)
    except np.linalg.LinAlgError:
        with pytest.raises(np.linalg.LinAlgError, match="singular"):
            _solution(A, r, x0, lower, upper)
        return
    x, cost = _solution(A, r, x0, lower, upper)
    size = _size(A, r, x0, lower, upper)
    assert np.all(x >= lower) and np.all(x <= upper)
    assert cost == pytest.approx(0.5 * np.sum((A @ (x - x0) + r) ** 2), rel=1e-9, abs=1e-12 * size)
    assert cost <= reference_cost + 1e-9 * size
    if _certified(A, r, x0, lower, upper)[1] >= 0.0:
        assert _optimality_gap(A, r, x0, lower, upper, x) <= 1e-9 * size
    else:
        assert np.array_equal(x, reference) and cost == reference_cost


def test_the_bvls_counterexample_is_solved_by_a_certified_face():
    """The kind of problem that reverted BVLS: the active-set path certifies a face (no
    fallback), whose answer is the enumeration's, bit for bit, and a KKT point."""
    A, r, x0, lower, upper = _BVLS_COUNTEREXAMPLE
    x, cost = _certified(A, r, x0, lower, upper)
    reference, reference_cost = _enumeration(A, r, x0, lower, upper)
    assert cost >= 0.0
    assert np.array_equal(x, reference) and cost == reference_cost
    assert _optimality_gap(A, r, x0, lower, upper, x) <= 1e-12 * _size(A, r, x0, lower, upper)


@pytest.mark.parametrize(
    "problem", [_WEAK_COLUMN, _HELD_OUTSIDE], ids=["weak column", "held variable outside"]
)
def test_a_face_without_a_certificate_falls_back_to_the_enumeration(problem):
    """No certified face (the free gradient of the weak column is the ridge's, far above its
    tolerance; the held variable is outside by more than the feasibility test allows), so
    the answer is the enumeration's, bit for bit, and a KKT point."""
    assert _certified(*problem)[1] == -1.0
    x, cost = _solution(*problem)
    reference, reference_cost = _enumeration(*problem)
    assert np.array_equal(x, reference) and cost == reference_cost
    assert _optimality_gap(*problem, x) <= 1e-12 * _size(*problem)


def _random_problem(rng):
    """Well-conditioned random problems of the kind the allocation solves: half of the
    unconstrained minimisers outside the box."""
    A = rng.normal(size=(3, 3)) * rng.choice([1e-3, 1.0, 1e3])
    r, x0 = rng.normal(size=3) * 3.0 * np.linalg.norm(A) / np.sqrt(3.0), rng.uniform(-0.5, 0.5, 3)
    lower, upper = -rng.uniform(0.2, 1.0, 3), rng.uniform(0.2, 1.0, 3)
    return A, r, x0, lower, upper


def test_box_least_squares_gives_the_enumerations_bits_on_well_conditioned_problems():
    """On random problems with cond(A) < 1e3 (one minimum, on one face), the answer and its
    cost are the enumeration's, bit for bit: the certified face is the one the enumeration
    picks, solved by the same function.  Measured: 2000 of 2000 here, and when this was
    written 100 000 of 100 000 such random problems (any condition number; 129 of them
    through the fallback); the floor allows ties between faces that rounding may break
    either way."""
    rng = np.random.default_rng(11)
    same = tested = 0
    while tested < 2000:
        problem = _random_problem(rng)
        if np.linalg.cond(problem[0]) >= 1e3:
            continue
        tested += 1
        x, cost = _solution(*problem)
        reference, reference_cost = _enumeration(*problem)
        same += np.array_equal(x, reference) and cost == reference_cost
    assert same >= 0.99 * tested


def test_box_least_squares_falls_back_to_the_enumeration_at_the_cap():
    """A problem where the active-set moves cycle past ACTIVE_SET_FACES faces without a
    certificate (129 in 100 000 of these random problems): box_least_squares then gives the
    enumeration's answer, bit for bit, and it is a KKT point."""
    rng = np.random.default_rng(2)
    for _ in range(20000):
        problem = _random_problem(rng)
        if _certified(*problem)[1] < 0.0:
            break
    else:
        pytest.fail(f"no random problem reached the cap of {ACTIVE_SET_FACES} faces")
    x, cost = _solution(*problem)
    reference, reference_cost = _enumeration(*problem)
    assert np.array_equal(x, reference) and cost == reference_cost
    assert _optimality_gap(*problem, x) <= 1e-12 * _size(*problem)
