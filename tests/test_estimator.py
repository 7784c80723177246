"""The identifier as a discrete-time python-control system: the same estimate as the
class it wraps, from the same samples, and the nominal model before any motion."""

import control
import numpy as np
import pytest

from ptlum.plant import NativePlant, PlantParams
from ptlum.plant.dynamics import inertia_coefficients
from ptlum.plant.identification import MomentumIdentifier
from ptlum.smc.estimator import identifier_output_names, identifier_system

NOMINAL = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
TRUE = PlantParams(0.22, 0.46, 0.52, 0.78, 0.0046, 0.0250)
Q0 = (2.8, 1.9)
DT = 1e-3


def _motion(steps: int):
    """Measured states at t_k and the torques applied from t_k, Pendubot, open loop."""
    arm = NativePlant("pendubot", TRUE)
    arm.reset(Q0)
    states, torques = [arm.state], []
    for k in range(steps):
        tau = np.array([0.3 * np.sin(4.0 * k * DT) + 0.2 * np.sin(9.0 * k * DT), 0.0])
        torques.append(tau)
        states.append(arm.step(DT, tau))
    torques.append(np.zeros(2))
    return np.array(states), np.array(torques)


def test_the_system_estimates_what_the_identifier_does():
    states, torques = _motion(600)
    system = identifier_system(NOMINAL, Q0, DT)
    time = np.arange(states.shape[0]) * DT
    response = control.input_output_response(system, time, np.hstack([states, torques]).T)
    # Output k uses the samples before t_k: states 1..k-1, each with the torque before it.
    reference = MomentumIdentifier(NOMINAL, Q0)
    for k in range(1, states.shape[0] - 1):
        reference.update(DT, states[k, :2], states[k, 2:], torques[k - 1])
    expected = reference.estimate()
    assert expected.identified
    assert response.outputs[:3, -1].tolist() == expected.theta.tolist()
    assert response.outputs[3, -1] == 1.0
    assert response.outputs[:3, -1] == pytest.approx(inertia_coefficients(TRUE), rel=2e-6)
    assert list(response.output_labels) == list(identifier_output_names())


def test_before_any_motion_the_outputs_are_the_nominal_model():
    system = identifier_system(NOMINAL, Q0, DT, friction=True)
    time = np.arange(50) * DT
    rest = np.tile([*Q0, 0.0, 0.0, 0.0, 0.0], (50, 1)).T
    outputs = control.input_output_response(system, time, rest).outputs
    assert np.all(outputs[-1] == 0.0)                       # not identified
    assert outputs[:3, -1].tolist() == list(inertia_coefficients(NOMINAL))
    assert outputs[3:7, -1].tolist() == [0.0] * 4           # no friction assumed


def test_a_bad_sample_time_names_it():
    with pytest.raises(ValueError, match="dt"):
        identifier_system(NOMINAL, Q0, 0.0)
