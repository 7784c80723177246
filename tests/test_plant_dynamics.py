"""The plant model against an independent symbolic derivation, and its basic algebra."""

import math

import numpy as np
import pytest
import sympy as sp

from ptlum.experiments.paper import case_names, paper_case, paper_cases
from ptlum.plant import PlantParams, dynamics

PRESET_NAMES = list(case_names())


def _symbolic_model():
    """M(q) and H(q, dq) from the Lagrangian, derived here without using ptlum's formulas."""
    t = sp.symbols("t")
    m1, m2, L1, L2, J1, J2 = sp.symbols("m1 m2 L1 L2 J1 J2", positive=True)
    q1, q2 = sp.Function("q1")(t), sp.Function("q2")(t)
    l1, l2 = L1 / 2, L2 / 2
    # Centres of mass in the horizontal plane (no gravity, so no potential energy).
    x1, y1 = l1 * sp.cos(q1), l1 * sp.sin(q1)
    x2 = L1 * sp.cos(q1) + l2 * sp.cos(q1 + q2)
    y2 = L1 * sp.sin(q1) + l2 * sp.sin(q1 + q2)
    v1 = sp.diff(x1, t) ** 2 + sp.diff(y1, t) ** 2
    v2 = sp.diff(x2, t) ** 2 + sp.diff(y2, t) ** 2
    # Link 2's absolute angular velocity is dq1 + dq2.
    kinetic = (m1 * v1 + m2 * v2) / 2 + J1 * sp.diff(q1, t) ** 2 / 2 \
        + J2 * (sp.diff(q1, t) + sp.diff(q2, t)) ** 2 / 2
    lagrangian = kinetic
    qs = [q1, q2]
    eqs = [sp.diff(sp.diff(lagrangian, sp.diff(q, t)), t) - sp.diff(lagrangian, q) for q in qs]
    a1, a2, w1, w2, s1, s2 = sp.symbols("a1 a2 w1 w2 s1 s2")
    subs = {sp.diff(q1, t, 2): a1, sp.diff(q2, t, 2): a2}
    eqs = [sp.expand(e.subs(subs)) for e in eqs]
    subs = {sp.diff(q1, t): w1, sp.diff(q2, t): w2}
    eqs = [e.subs(subs).subs({q1: s1, q2: s2}) for e in eqs]
    mass = sp.Matrix([[sp.diff(e, a) for a in (a1, a2)] for e in eqs])
    bias = sp.Matrix([e.subs({a1: 0, a2: 0}) for e in eqs])
    args = (m1, m2, L1, L2, J1, J2, s1, s2, w1, w2)
    return sp.lambdify(args, mass, "numpy"), sp.lambdify(args, bias, "numpy")


@pytest.fixture(scope="module")
def symbolic():
    return _symbolic_model()


def _random_states(rng, n):
    q = rng.uniform(-2 * np.pi, 2 * np.pi, size=(n, 2))
    dq = rng.uniform(-10.0, 10.0, size=(n, 2))
    return q, dq


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_mass_matrix_and_bias_match_lagrangian(symbolic, name):
    mass_fn, bias_fn = symbolic
    params = paper_case(name).params
    q, dq = _random_states(np.random.default_rng(1), 250)
    values = (params.m1, params.m2, params.L1, params.L2, params.J1, params.J2)
    expected_mass = np.array([np.array(mass_fn(*values, *q[i], *dq[i]), dtype=float)
                              for i in range(len(q))])
    expected_bias = np.array([np.array(bias_fn(*values, *q[i], *dq[i]), dtype=float).ravel()
                              for i in range(len(q))])
    assert np.max(np.abs(dynamics.mass_matrix(params, q) - expected_mass)) <= 1e-10
    assert np.max(np.abs(dynamics.bias(params, q, dq) - expected_bias)) <= 1e-10


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_mass_matrix_symmetric_positive_definite(name):
    params = paper_case(name).params
    q, _ = _random_states(np.random.default_rng(2), 500)
    mass = dynamics.mass_matrix(params, q)
    assert np.array_equal(mass, np.swapaxes(mass, -1, -2))
    assert np.all(np.linalg.eigvalsh(mass) > 0.0)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_inverse_dynamics_inverts_forward_dynamics(name):
    params = paper_case(name).params
    rng = np.random.default_rng(3)
    q, dq = _random_states(rng, 500)
    tau = rng.uniform(-40.0, 40.0, size=(500, 2))
    ddq = dynamics.forward_dynamics(params, q, dq, tau)
    assert np.max(np.abs(dynamics.inverse_dynamics(params, q, dq, ddq) - tau)) <= 1e-10


def test_functions_broadcast_over_batch_dimensions():
    params = paper_case("sim1_pp").params
    rng = np.random.default_rng(4)
    q, dq = rng.normal(size=(3, 5, 2)), rng.normal(size=(3, 5, 2))
    assert dynamics.mass_matrix(params, q).shape == (3, 5, 2, 2)
    assert dynamics.bias(params, q, dq).shape == (3, 5, 2)
    assert dynamics.forward_dynamics(params, q, dq, dq).shape == (3, 5, 2)
    assert dynamics.kinetic_energy(params, q, dq).shape == (3, 5)
    one = dynamics.momentum(params, q[1, 2], dq[1, 2])
    assert np.array_equal(dynamics.momentum(params, q, dq)[1, 2], one)


def test_kinetic_energy_is_half_dq_m_dq():
    params = paper_case("sim2_pa").params
    q, dq = np.array([0.3, -1.2]), np.array([2.0, -0.5])
    expected = 0.5 * dq @ dynamics.mass_matrix(params, q) @ dq
    assert math.isclose(float(dynamics.kinetic_energy(params, q, dq)), expected, rel_tol=1e-14)


FIELDS = ("m1", "m2", "L1", "L2", "J1", "J2")


@pytest.mark.parametrize("field", FIELDS)
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), -float("inf")])
def test_plant_params_reject_bad_values(field, bad):
    values = dict(m1=1.0, m2=1.0, L1=1.0, L2=1.0, J1=0.1, J2=0.1)
    values[field] = bad
    with pytest.raises(ValueError, match=rf"PlantParams\.{field} .*{bad!r}"):
        PlantParams(**values)


def test_plant_params_reject_non_numbers_and_are_immutable():
    with pytest.raises(ValueError, match="PlantParams.m1 must be a number"):
        PlantParams(m1="1", m2=1.0, L1=1.0, L2=1.0, J1=0.1, J2=0.1)
    params = paper_case("sim1_pp").params
    with pytest.raises(AttributeError):
        params.m1 = 3.0
    assert params.l1 == params.L1 / 2 and params.l2 == params.L2 / 2


def test_slender_rod_inertias_of_the_corrected_presets():
    # docs/errata.md E2: Table 2's J_i are m_i L_i^2 / 12 (about the centre of mass).
    for case in paper_cases().values():
        p = case.params
        assert math.isclose(p.J1, p.m1 * p.L1**2 / 12, rel_tol=2e-2)
        assert math.isclose(p.J2, p.m2 * p.L2**2 / 12, rel_tol=2e-2)
