"""The imperfect-arm wrapper: exact when perfect, and each imperfection as documented."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ptlum.plant import (
    Imperfections,
    ImperfectPlant,
    NativePlant,
    PlantParams,
    Pulse,
    System,
    random_pulses,
)

ARM = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
H = 1e-3
Q0, DQ0 = (2.8, 1.9), (0.4, -0.3)
N_NOISE = 5000


class RecordingPlant:
    """A fake inner plant: records the torques it receives; its state is a counter, so
    the k-th true state (k steps after reset) is known exactly."""

    implementation = "recording"

    def __init__(self, system=System.PENDUBOT):
        self.system = system
        self.taus, self.dists = [], []
        self.closed = False

    def reset(self, q0, dq0=(0.0, 0.0), t0=0.0):
        self._x = np.array([*q0, *dq0], dtype=float)
        self._t = float(t0)
        self.taus, self.dists = [], []

    def step(self, h, tau, tau_dist=None):
        self.taus.append(np.array(tau, dtype=float))
        self.dists.append(np.zeros(2) if tau_dist is None else np.array(tau_dist, dtype=float))
        self._x = self._x + 1.0
        self._t += h
        return self._x.copy()

    @property
    def state(self):
        return self._x.copy()

    @property
    def time(self):
        return self._t

    def close(self):
        self.closed = True


def _torque(k):
    return [0.3 * math.sin(7e-3 * k), -0.2 + 1e-4 * k]


def test_no_imperfections_is_the_inner_plant_bit_for_bit():
    plain, wrapped = NativePlant("pendubot", ARM), ImperfectPlant(NativePlant("pendubot", ARM))
    plain.reset(Q0, DQ0)
    wrapped.reset(Q0, DQ0)
    assert wrapped.state.tobytes() == plain.state.tobytes()
    for k in range(500):
        dist = None if k % 2 else [1e-3 * k, -0.01]
        expected, got = plain.step(H, _torque(k), dist), wrapped.step(H, _torque(k), dist)
        assert got.tobytes() == expected.tobytes()
        assert wrapped.state.tobytes() == plain.state.tobytes()
        assert wrapped.true_state.tobytes() == plain.state.tobytes()
        assert wrapped.time == plain.time
    assert wrapped.implementation == "native"
    assert wrapped.system is System.PENDUBOT


def test_forwarding_and_context_manager():
    inner = RecordingPlant(None)
    with ImperfectPlant(inner, Imperfections(q_noise=0.1)) as plant:
        assert plant.implementation == "recording"
        assert plant.system is None
        plant.reset((0.0, 0.0), t0=2.5)
        plant.step(H, [1.0, 2.0])
        assert plant.time == pytest.approx(2.501)
    assert inner.closed


def _measurement_errors(imperfections, steps=N_NOISE):
    plant = ImperfectPlant(NativePlant("pendubot", ARM), imperfections)
    plant.reset(Q0, DQ0)
    errors = []
    for k in range(steps):
        measured = plant.step(H, _torque(k))
        assert np.array_equal(plant.state, measured)        # one draw per point
        errors.append(measured - plant.true_state)
    return np.array(errors)


def test_measurement_noise_statistics():
    q_sigma, dq_sigma = 2e-3, 0.05
    errors = _measurement_errors(Imperfections(q_noise=q_sigma, dq_noise=dq_sigma, seed=3))
    sigma = np.array([q_sigma, q_sigma, dq_sigma, dq_sigma])
    # The sample std of 5000 Gaussians has relative standard error 1/sqrt(2 N) = 1 %:
    # 10 % is 10 of them, so only a wrong sigma (or a unit slip) fails.
    assert np.all(np.abs(errors.std(axis=0) / sigma - 1.0) < 0.10)
    # The sample mean has standard error sigma / sqrt(N); 5 of them (p ~ 6e-7 per entry
    # for unbiased noise) still catches a bias of a tenth of sigma.
    assert np.all(np.abs(errors.mean(axis=0)) < 5.0 * sigma / math.sqrt(N_NOISE))
    # Independent entries: no correlation between the angle noises beyond 5 / sqrt(N).
    assert abs(np.corrcoef(errors[:, 0], errors[:, 1])[0, 1]) < 5.0 / math.sqrt(N_NOISE)


def test_one_noise_alone_leaves_the_other_entries_exact():
    errors = _measurement_errors(Imperfections(dq_noise=0.05), steps=50)
    assert np.all(errors[:, :2] == 0.0)
    assert np.all(errors[:, 2:] != 0.0)


@pytest.mark.parametrize("n", [1, 3, 20])
def test_delay_shifts_the_measurement_by_whole_steps(n):
    plain = NativePlant("pendubot", ARM)
    delayed = ImperfectPlant(NativePlant("pendubot", ARM), Imperfections(delay=n * H))
    plain.reset(Q0, DQ0)
    delayed.reset(Q0, DQ0)
    initial = plain.state
    assert np.array_equal(delayed.state, initial)
    truth, measured = [initial], [delayed.state]
    for k in range(200):
        truth.append(plain.step(H, _torque(k)))
        measured.append(delayed.step(H, _torque(k)))
        assert np.array_equal(delayed.true_state, truth[-1])
    truth, measured = np.array(truth), np.array(measured)
    assert np.array_equal(measured[:n + 1], np.repeat(initial[None], n + 1, axis=0))
    assert np.array_equal(measured[n:], truth[:len(truth) - n])


def test_delay_restarts_at_reset():
    plant = ImperfectPlant(RecordingPlant(), Imperfections(delay=2 * H))
    plant.reset((0.0, 0.0))
    measured = [plant.step(H, [0.0, 0.0])[0] for _ in range(4)]
    assert measured == [0.0, 0.0, 1.0, 2.0]
    plant.reset((10.0, 0.0))
    assert [plant.step(H, [0.0, 0.0])[0] for _ in range(3)] == [10.0, 10.0, 11.0]


def _applied(imperfections, commands, system=System.PENDUBOT):
    inner = RecordingPlant(system)
    plant = ImperfectPlant(inner, imperfections)
    plant.reset((0.0, 0.0))
    for command in commands:
        plant.step(H, command)
    return np.array(inner.taus)


@pytest.mark.parametrize("k", [0.05, 0.3, 1.0, 1.5, 2.0])
@pytest.mark.parametrize("system", [System.PENDUBOT, System.ACROBOT])
def test_torque_response_to_a_step_command(k, system):
    command = [0.0, 0.0]
    command[system.active], command[system.passive] = 1.7, 5.0
    applied = _applied(Imperfections(torque_response=k), [command] * 60, system)
    n = np.arange(1, 61)
    # Closed form of the recursion from rest, tau_n = 1.7 (1 - (1 - k)^n): the two differ
    # by the rounding of n recursive steps only (each error is damped by |1 - k| <= 1).
    assert np.allclose(applied[:, system.active], 1.7 * (1.0 - (1.0 - k) ** n),
                       rtol=0.0, atol=1e-13)
    assert np.all(applied[:, system.passive] == 5.0)   # passed on as given
    if k == 1.0:
        assert np.all(applied[:, system.active] == 1.7)    # ideal: exactly the command
    if k > 1.0:
        assert applied[0, system.active] == pytest.approx(1.7 * k)   # overshoots at once


def test_torque_response_follows_a_changing_command():
    commands = [[math.sin(0.05 * j), 0.0] for j in range(100)]
    applied = _applied(Imperfections(torque_response=0.4), commands)[:, 0]
    tau = 0.0
    for j in range(100):
        tau = tau + 0.4 * (commands[j][0] - tau)
        assert applied[j] == tau


def test_fully_actuated_arm_filters_both_joints():
    applied = _applied(Imperfections(torque_response=0.5), [[1.0, -2.0]] * 2, system=None)
    assert applied.tolist() == [[0.5, -1.0], [0.75, -1.5]]


def test_torque_noise_statistics():
    sigma = 0.02
    commands = [_torque(k) for k in range(N_NOISE)]
    applied = _applied(Imperfections(torque_noise=sigma, seed=11), commands)
    noise = applied[:, 0] - np.array(commands)[:, 0]
    # Same bounds as the measurement noise: 10 standard errors on the std, 5 on the mean.
    assert abs(noise.std() / sigma - 1.0) < 0.10
    assert abs(noise.mean()) < 5.0 * sigma / math.sqrt(N_NOISE)
    assert np.array_equal(applied[:, 1], np.array(commands)[:, 1])   # passive untouched


def test_torque_noise_adds_to_the_lagging_actuator():
    k, sigma = 0.5, 0.01
    noisy = _applied(Imperfections(torque_response=k, torque_noise=sigma), [[1.0, 0.0]] * 200)
    clean = _applied(Imperfections(torque_response=k), [[1.0, 0.0]] * 200)
    # The noise is on the output, not fed back through the actuator: it stays white.
    difference = noisy[:, 0] - clean[:, 0]
    assert abs(np.corrcoef(difference[1:], difference[:-1])[0, 1]) < 5.0 / math.sqrt(200)
    assert abs(difference.std() / sigma - 1.0) < 0.25    # 200 samples: 5 % standard error


def test_a_pulse_integrates_to_its_area():
    amplitude, sigma, center = -0.3, 0.05, 0.5
    inner = RecordingPlant()
    plant = ImperfectPlant(inner, Imperfections(pulses=[(2, center, sigma, amplitude)]))
    plant.reset((0.0, 0.0))
    for _ in range(1000):
        plant.step(H, [0.0, 0.0], [0.01, 0.0])
    dists = np.array(inner.dists)
    assert np.all(dists[:, 0] == 0.01)                        # the given disturbance kept
    assert dists[0, 1] == pytest.approx(amplitude * math.exp(-0.5 * (center / sigma) ** 2))
    assert dists[500, 1] == pytest.approx(amplitude, rel=1e-9)  # held at the step's start
    # The sum h * sum_k g(k h) is a left Riemann sum of a Gaussian over [0, 1 s], which
    # holds the pulse to +-10 sigma (missing mass erfc(10 / sqrt 2) ~ 2e-23). By Poisson
    # summation its error on the whole line is ~ 2 exp(-2 pi^2 sigma^2 / h^2) ~ e^-4900:
    # nothing but the rounding of 1000 additions (~1e-13) is left, so 1e-9 is generous.
    area = H * dists[:, 1].sum()
    assert area == pytest.approx(amplitude * sigma * math.sqrt(2.0 * math.pi), rel=1e-9)


def test_pulses_are_on_the_inner_plants_clock():
    inner = RecordingPlant()
    imperfections = Imperfections(pulses=[(1, 10.2, 0.05, 0.4), (1, 10.3, 0.1, -0.1)])
    plant = ImperfectPlant(inner, imperfections)
    plant.reset((0.0, 0.0), t0=10.0)
    for _ in range(400):
        plant.step(H, [0.0, 0.0])
    times = 10.0 + H * np.arange(400)
    assert np.allclose(np.array(inner.dists), imperfections.pulse_profile(times),
                       rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("seed", range(100))
def test_random_pulses_respect_count_ranges_and_gap(seed):
    tau_bound = 6.0
    pulses = random_pulses(seed, tau_bound)
    assert len(pulses) == 6
    assert sorted(p.joint for p in pulses) == [1, 1, 1, 2, 2, 2]
    centers = [p.center for p in pulses]
    assert centers == sorted(centers)
    assert all(0.0 <= c <= 7.0 for c in centers)
    assert np.all(np.diff(centers) >= 1.0 - 1e-12)
    assert all(0.05 <= p.sigma <= 0.1 for p in pulses)
    assert all(0.1 * tau_bound <= abs(p.amplitude) <= 0.5 * tau_bound for p in pulses)
    assert Imperfections(pulses=pulses).pulses == pulses


def test_random_pulses_signs_seeds_and_generators():
    amplitudes = np.array([p.amplitude for s in range(100) for p in random_pulses(s, 1.0)])
    assert 0.35 < np.mean(amplitudes > 0) < 0.65            # 600 signs: 2 % standard error
    assert random_pulses(5, 2.0) == random_pulses(np.random.default_rng(5), 2.0)
    assert random_pulses(5, 2.0) != random_pulses(6, 2.0)
    with pytest.raises(ValueError, match="do not fit"):
        random_pulses(0, 1.0, duration=4.0)
    with pytest.raises(ValueError, match="tau_bound"):
        random_pulses(0, -1.0)
    with pytest.raises(ValueError, match="sigma"):
        random_pulses(0, 1.0, sigma=(0.0, 0.1))


def _measured_run(plant, steps=30):
    plant.reset(Q0, DQ0)
    return np.array([plant.state] + [plant.step(H, _torque(k)) for k in range(steps)])


def test_same_seed_same_noise_and_reset_restarts_it():
    noisy = Imperfections(q_noise=1e-3, dq_noise=1e-2, torque_noise=0.01, seed=42)
    first = ImperfectPlant(NativePlant("pendubot", ARM), noisy)
    second = ImperfectPlant(NativePlant("pendubot", ARM), noisy)
    run = _measured_run(first)
    assert np.array_equal(run, _measured_run(second))
    assert np.array_equal(run, _measured_run(first))            # reset restarts the noise
    other = ImperfectPlant(NativePlant("pendubot", ARM), Imperfections(
        q_noise=1e-3, dq_noise=1e-2, torque_noise=0.01, seed=43))
    assert not np.array_equal(run, _measured_run(other))


def test_measurement_noise_does_not_depend_on_torque_noise():
    # Fake plant: its true state ignores the torque, so only the streams could differ.
    sensor_only = ImperfectPlant(RecordingPlant(), Imperfections(q_noise=1e-3, seed=4))
    both = ImperfectPlant(RecordingPlant(), Imperfections(q_noise=1e-3, torque_noise=1.0,
                                                           seed=4))
    assert np.array_equal(_measured_run(sensor_only), _measured_run(both))


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"q_noise": -1e-3}, "q_noise"),
    ({"dq_noise": float("nan")}, "dq_noise"),
    ({"delay": -0.001}, "delay"),
    ({"torque_noise": "0.1"}, "torque_noise"),
    ({"torque_response": 0.0}, "torque_response"),
    ({"torque_response": 2.01}, "torque_response"),
    ({"torque_response": float("inf")}, "torque_response"),
    ({"pulses": [(3, 1.0, 0.05, 0.1)]}, r"pulses\[0\]: joint"),
    ({"pulses": [(1, 1.0, 0.05, 0.1), (True, 1.0, 0.05, 0.1)]}, r"pulses\[1\]: joint"),
    ({"pulses": [(1, 1.0, 0.0, 0.1)]}, r"pulses\[0\]: sigma"),
    ({"pulses": [(1, float("nan"), 0.05, 0.1)]}, r"pulses\[0\]: center"),
    ({"pulses": [(1, 1.0, 0.05)]}, r"pulses\[0\] must be"),
    ({"pulses": 5}, "pulses"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
])
def test_bad_values_are_named(kwargs, field):
    with pytest.raises(ValueError, match=f"Imperfections.{field}"):
        Imperfections(**kwargs)


def test_delay_not_a_whole_number_of_steps():
    imperfections = Imperfections(delay=0.0015)
    with pytest.raises(ValueError, match=r"Imperfections.delay \(0.0015 s\).*1.5 steps"):
        ImperfectPlant(RecordingPlant(), imperfections, communication_step=H)
    plant = ImperfectPlant(RecordingPlant(), imperfections)
    plant.reset((0.0, 0.0))
    with pytest.raises(ValueError, match="whole number of communication steps"):
        plant.step(H, [0.0, 0.0])
    assert plant.plant.taus == []                      # refused before the plant moved
    plant.step(5e-4, [0.0, 0.0])                       # 3 steps of 0.5 ms: fine
    with pytest.raises(ValueError, match="needs one communication step"):
        plant.step(1e-3, [0.0, 0.0])


def test_wrong_arguments():
    with pytest.raises(TypeError, match="Imperfections"):
        ImperfectPlant(RecordingPlant(), {"q_noise": 0.1})
    with pytest.raises(TypeError, match="no reset"):
        ImperfectPlant(object())
    with pytest.raises(RuntimeError, match="reset"):
        ImperfectPlant(RecordingPlant(), Imperfections(q_noise=0.1)).step(H, [0.0, 0.0])


def test_pulse_is_a_named_tuple():
    pulse = Imperfections(pulses=[[2, 1, 0.1, -1]]).pulses[0]
    assert pulse == Pulse(2, 1.0, 0.1, -1.0)
    assert isinstance(pulse.center, float) and isinstance(pulse.joint, int)


def test_applied_torque_and_disturbance_are_what_the_inner_plant_received():
    for imperfections in (Imperfections(), Imperfections(
            torque_response=0.7, torque_noise=0.05, pulses=[(2, 0.01, 0.005, 0.2)])):
        inner = RecordingPlant()
        plant = ImperfectPlant(inner, imperfections)
        plant.reset((0.0, 0.0))
        assert plant.applied_torque.tolist() == [0.0, 0.0]
        for k in range(30):
            plant.step(H, _torque(k), None if k % 3 else [0.1, -0.1])
            assert np.array_equal(plant.applied_torque, inner.taus[-1])
            assert np.array_equal(plant.applied_disturbance, inner.dists[-1])
        plant.reset((0.0, 0.0))
        assert plant.applied_disturbance.tolist() == [0.0, 0.0]


def test_a_pulse_cut_by_the_start_integrates_to_its_impulse():
    pulse = Pulse(2, 0.02, 0.05, 0.4)          # centred 0.4 sigma after the start
    inner = RecordingPlant()
    plant = ImperfectPlant(inner, Imperfections(pulses=[pulse]))
    plant.reset((0.0, 0.0))
    for _ in range(1000):
        plant.step(H, [0.0, 0.0])
    # A left Riemann sum from the step at 0 s: by Euler-Maclaurin it is the integral plus
    # h g(0) / 2 (0.6 % of it here), then h^2 g'(0) / 12, 7e-6 of it.
    dists = np.array(inner.dists)[:, 1]
    area = H * dists.sum() - H * dists[0] / 2
    assert area == pytest.approx(pulse.impulse(0.0, 1.0), rel=2e-5)
    assert pulse.impulse() == pytest.approx(0.4 * 0.05 * math.sqrt(2 * math.pi), rel=1e-15)


def test_the_acrobots_shoulder_momentum_is_its_pulses_net_impulse():
    """No torque but the pulses' on the Acrobot's shoulder, no gravity, T independent of
    q1: p1 = m11 dq1 + m12 dq2 changes by their impulse alone, whatever the elbow does
    (the robustness benchmark's bound on the Acrobot's perturbations)."""
    from ptlum.plant.dynamics import mass_matrix

    pulses = Imperfections(pulses=[(1, 0.5, 0.05, 0.8), (2, 1.2, 0.08, -0.6),
                                   (1, 2.0, 0.1, 0.3), (2, 3.0, 0.06, 0.5)]).pulses
    plant = ImperfectPlant(NativePlant("acrobot", ARM), Imperfections(pulses=pulses))
    plant.reset((0.3, -0.2))
    for k in range(4000):
        state = plant.step(H, [0.0, 0.4 * math.sin(5.0 * k * H)])
    p1 = mass_matrix(ARM, state[:2])[0] @ state[2:]
    net = sum(p.impulse(0.0, 4.0) for p in pulses if p.joint == 1)
    assert net == pytest.approx(0.1755, abs=1e-4)
    # The pulses are held over each 1 ms step (a Riemann sum, ~1e-13 off the integral
    # away from the start) and RK4 keeps p1 to its truncation error: measured 5e-12.
    assert p1 == pytest.approx(net, abs=1e-9)
