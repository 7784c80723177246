"""Closed-form basis of the active joint's velocity (docs/basis.md)."""

import numpy as np
import pytest
from scipy.integrate import quad

from ptlum.experiments.paper import paper_cases
from ptlum.planner import basis

TF = 3.0
RNG = np.random.default_rng(11)
LOWER, UPPER = basis.bounds(TF)
VECTORS = np.vstack([[c.table3 for c in paper_cases().values()],
                     LOWER + (UPPER - LOWER) * RNG.random((4, 9))])


def test_bounds_are_the_papers_domain():
    assert np.allclose(LOWER, [0.01] * 3 + [-4.0] * 6)
    assert np.allclose(UPPER, [2.5, 1.0, 0.5] + [4.0] * 6)


@pytest.mark.parametrize("p", VECTORS)
def test_closed_form_position_is_the_integral_of_velocity(p):
    # Adaptive quadrature split at the breakpoints (the integrand is smooth between
    # them) is good to its 1e-12 tolerance; 1e-11 leaves room for its rounding.
    edges = basis.breakpoints(p, TF)
    t = np.linspace(0.0, TF, 13)
    numeric = [0.7 + quad(lambda s: basis.velocity(p, [s], TF)[0], 0.0, end,
                          points=[e for e in edges if 0.0 < e < end] or None,
                          epsabs=1e-12, epsrel=1e-12, limit=200)[0] for end in t]
    assert np.max(np.abs(basis.position(p, t, TF, 0.7) - numeric)) < 1e-11


@pytest.mark.parametrize("p", VECTORS)
def test_velocity_is_zero_at_both_ends(p):
    assert np.allclose(basis.velocity(p, [0.0, TF], TF), 0.0, atol=1e-15)


@pytest.mark.parametrize("p", VECTORS)
def test_acceleration_is_the_derivative_of_velocity(p):
    step = 1e-6
    # away from the breakpoints, where the jerk jumps and a difference straddling the
    # jump is off by step * jump / 2, not by the O(step^2) checked here
    t = np.linspace(0.01, TF - 0.01, 301)
    edges = basis.breakpoints(p, TF)
    t = t[np.min(np.abs(t[:, None] - edges[None, :]), axis=1) > 10 * step]
    central = (basis.velocity(p, t + step, TF) - basis.velocity(p, t - step, TF)) / (2 * step)
    # central difference error ~ step^2 * jerk' (jerk <= ~1e3 rad/s^3 here) plus rounding
    assert np.max(np.abs(basis.acceleration(p, t, TF) - central)) < 1e-6


@pytest.mark.parametrize("j", range(6))
def test_each_basis_integrates_to_half_segment_plus_plateau(j):
    rho = np.array([1.3, 0.4, 0.2])
    p = np.concatenate([rho, np.eye(6)[j]])
    k = basis.BASIS_ORDER[j]
    expected = (TF / k + rho[k - 1]) / 2.0
    area, _ = quad(lambda t: basis.velocity(p, [t], TF)[0], 0.0, TF,
                   points=basis.breakpoints(p, TF)[1:-1], epsabs=1e-13)
    assert area == pytest.approx(expected, abs=1e-10)
    assert basis.position(p, [TF], TF)[0] == pytest.approx(expected, abs=1e-14)


def test_batch_shapes_broadcast():
    t = np.linspace(0.0, TF, 7)
    batch = VECTORS[:4].reshape(2, 2, 9)
    assert basis.velocity(batch, t, TF).shape == (2, 2, 7)
    assert np.allclose(basis.position(batch, t, TF)[1, 0], basis.position(batch[1, 0], t, TF))


def test_breakpoints_are_segment_and_ramp_ends():
    p = np.array([1.0, 0.5, 0.2] + [1.0] * 6)
    # T1 = 1.0, T2 = 0.5, T3 = 0.4
    expected = [0.0, 0.4, 0.5, 0.6, 1.0, 1.4, 1.5, 1.6, 2.0, 2.4, 2.5, 2.6, 3.0]
    assert np.allclose(basis.breakpoints(p, TF), expected)


def test_bad_parameter_vectors_are_rejected():
    with pytest.raises(ValueError, match=r"K \+ K\(K\+1\)/2 entries \(9 for the paper"):
        basis.velocity(np.zeros(8), [0.0], TF)
    with pytest.raises(ValueError, match="finite"):
        basis.velocity(np.full(9, np.nan), [0.0], TF)
    with pytest.raises(ValueError, match="rho"):
        basis.velocity(np.array([3.0, 0.1, 0.1] + [0.0] * 6), [0.0], TF)


@pytest.mark.parametrize("orders", [1, 2, 4, 5])
def test_any_number_of_orders_integrates_to_its_plateaus(orders):
    # Each V_ki integrates to (tf/k + rho_k)/2 over its segment, whatever K is.
    family = basis.Family(orders=orders, min_ramp=0.1)
    lower, upper = family.bounds(TF)
    rng = np.random.default_rng(orders)
    p = lower + (upper - lower) * rng.random(family.n_params)
    order, index = basis.basis_layout(orders)
    betas = p[orders:]
    expected = sum(b * (TF / k + p[k - 1]) / 2 for b, k in zip(betas, order, strict=True))
    t = np.linspace(0.0, TF, 30001)
    q = basis.position(p, t, TF)
    assert q[-1] == pytest.approx(expected, rel=1e-12)
    # ... and the closed-form position is the integral of the velocity (trapezoid, 0.1 ms).
    v = basis.velocity(p, t, TF)
    assert np.trapezoid(v, t) == pytest.approx(q[-1], abs=1e-7)
    assert v[0] == v[-1] == 0.0 and len(basis.breakpoints(p, TF)) <= 4 * len(order) + 2


def test_a_family_too_long_for_tf_names_the_limit():
    with pytest.raises(ValueError, match=r"too short for 5 orders with ramps of at least "
                                         r"0.25 s: it must exceed .* = 2.55 s"):
        basis.Family(orders=5).bounds(2.0)
    assert basis.Family(orders=5, min_ramp=0.05).bounds(2.0)[1][4] == pytest.approx(0.3)


def test_a_fitted_vector_stays_in_its_family():
    """fit_velocity: plateaus clipped into their range, betas into +-beta_max, so that a
    warm start is a point of the search domain."""
    from ptlum.planner.basis import Family, fit_velocity

    family = Family(orders=3, min_ramp=0.1)
    t = np.linspace(0.0, 2.0, 201)
    p = fit_velocity(t, 50.0 * np.sin(np.pi * t / 2.0), 2.0, family, rho=[9.0, 0.0, 0.3])
    lower, upper = family.bounds(2.0)
    assert np.all(p >= lower) and np.all(p <= upper)
    assert p[3] == family.beta_max                     # the first order's beta, clipped
    assert p[0] == upper[0] and p[1] == lower[1]      # the plateaus, clipped
