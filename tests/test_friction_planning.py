"""Plans, the controller and re-plans that account for joint friction."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ptlum.experiments.config.experiment import SimulationSpec
from ptlum.experiments.paper import paper_case
from ptlum.experiments.planning import plan_experiment
from ptlum.experiments.run import simulate
from ptlum.planner import kernel, plan_task
from ptlum.planner.replay import replay
from ptlum.planner.task import Task
from ptlum.plant import Friction
from ptlum.smc import SMCGains, sliding_mode_terms
from ptlum.smc.replan import ReplanSettings

ARM = paper_case("sim1_pp").params
TABLE3 = np.array([1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804])
# Viscous and Coulomb friction on both joints, at the top of the robustness grid's range.
FRICTION = Friction(b1=0.03, b2=0.04, cf1=0.05, cf2=0.06)


def _task(system: str, dq0=(0.0, 0.0), friction=FRICTION) -> Task:
    return Task(system, ARM, (2.8, 1.9), (2.01, 0.94), 3.0, dq0=dq0, friction=friction)


def _dop853_end(task: Task, p, max_step: float = 5e-3) -> np.ndarray:
    # max_step keeps DOP853 from stepping over the Coulomb law's turnover: 5e-3 s gives
    # the ends of 1e-3 s within 1.1e-9 (measured on the four cases below) at a third of
    # the cost; with viscous friction alone 1e-2 s is within 6e-11 of them.
    solution = solve_ivp(task.constraint_rhs(p), (0.0, task.tf), [task.q_p0, task.dq_p0],
                         method="DOP853", rtol=1e-12, atol=1e-13, max_step=max_step)
    return solution.y[:, -1] - [task.q_pd, 0.0]


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
@pytest.mark.parametrize("dq0", [(0.0, 0.0), (0.3, -0.2)])
def test_the_kernel_with_friction_matches_dop853(system, dq0):
    # The smooth Coulomb law turns over within 0.01 rad/s; the kernel shortens its steps
    # there (kernel._coulomb_step) and keeps the passive end within 2e-7 of DOP853 on the
    # default search grid (measured at most 1.3e-7 on random vectors; 4e-7 allowed).
    task = _task(system, dq0)
    result = kernel.evaluate_swarm(task, TABLE3[None])
    assert np.abs(result.residuals[0, 1:] - _dop853_end(task, TABLE3)).max() < 4e-7
    # Viscous friction alone adds no stiffness worth a step: within 1e-9.
    viscous = _task(system, dq0, Friction(b1=0.03, b2=0.04))
    assert np.abs(kernel.evaluate_swarm(viscous, TABLE3[None]).residuals[0, 1:]
                  - _dop853_end(viscous, TABLE3, max_step=1e-2)).max() < 1e-9


def test_friction_changes_the_motion_and_the_torque():
    # A test that the friction is in the kernel at all: the passive end moves by
    # tenths of a radian, and the active torque pays the active joint's friction.
    plain, rough = _task("pendubot", friction=Friction()), _task("pendubot")
    ends = [kernel.evaluate_swarm(t, TABLE3[None]).residuals[0, 1] for t in (plain, rough)]
    assert abs(ends[1] - ends[0]) > 0.1
    tau = kernel.passive_trajectory(rough, TABLE3).tau_a
    motion = kernel.passive_trajectory(rough, TABLE3)
    replayed = replay(rough, TABLE3, samples=motion.t.size)
    assert np.abs(np.interp(replayed.t, motion.t, tau) - replayed.tau[:, 0]).max() < 1e-5


def _central_differences(task: Task, p, step: float = 1e-5) -> np.ndarray:
    numeric = np.empty((3, p.size))
    for i in range(p.size):
        up, down = p.copy(), p.copy()
        up[i] += step
        down[i] -= step
        numeric[:, i] = (kernel.evaluate_sensitivities(task, up).residuals
                         - kernel.evaluate_sensitivities(task, down).residuals) / (2 * step)
    return numeric


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_the_sensitivities_with_friction_match_central_differences(system):
    # Viscous friction: the grid does not depend on p, and the forward sensitivities are
    # the derivatives of the kernel's own map (measured 2e-9 against entries up to 2.4).
    viscous = _task(system, (0.3, -0.2), Friction(b1=0.03, b2=0.04))
    exact = kernel.evaluate_sensitivities(viscous, TABLE3).residuals_jacobian
    assert np.abs(exact - _central_differences(viscous, TABLE3)).max() < 2e-8
    # Coulomb friction: the steps near a velocity reversal follow the state, so the map's
    # grid moves with p and its differences are not quite the motion's derivatives
    # (measured 1.7e-6 on the Pendubot, 1.7e-7 on the Acrobot).
    task = _task(system, (0.3, -0.2))
    exact = kernel.evaluate_sensitivities(task, TABLE3).residuals_jacobian
    assert np.abs(exact - _central_differences(task, TABLE3)).max() < 5e-6


def test_a_plan_with_friction_lands_on_an_independent_replay():
    task = _task("pendubot")
    plan = plan_task(task, tau_max=3.0)
    replayed = replay(task, plan.p)
    # The replay (DOP853 on the constraint, inverse dynamics plus friction) lands it as
    # the kernel does: h within the planner's tolerance and the torque within its bound.
    assert replayed.h < 1e-6
    assert replayed.peak_abs_tau_a <= 3.0 + 1e-6
    assert abs(replayed.tau[:, 1]).max() < 1e-9            # the passive joint is free
    # The same motion on the frictionless arm misses: the friction is what it plans for.
    assert replay(replace(task, friction=Friction()), plan.p).h > 1e-2


def test_the_law_compensates_the_models_friction():
    gains = SMCGains(mu=0.2, phi=1.0, eps=1.3, zeta=0.01)
    theta = (0.25, 0.1, 0.107)
    state = (2.8, 1.9, 0.4, -0.3)
    args = (theta, 0, *state, 2.8, 0.4, 0.0, gains.mu, gains.phi, gains.eps, gains.zeta)
    floats = {"cos": np.cos, "sin": np.sin, "absolute": abs}
    plain = sliding_mode_terms(*args, **floats)[0]
    assert sliding_mode_terms(*args, **floats, friction=(0.0, 0.0, 0.0, 0.0))[0] == plain
    # Only joint 1's friction, at a state on the reference: the torque pays it exactly
    # (b1 dq1 + cf1 tanh(dq1 / 0.01)), since the passive joint's balance is untouched.
    with_b1 = sliding_mode_terms(*args, **floats, friction=(0.05, 0.0, 0.02, 0.0))[0]
    assert with_b1 - plain == pytest.approx(0.05 * 0.4 + 0.02 * np.tanh(40.0), rel=1e-12)


def test_identified_friction_lands_an_arm_the_frictionless_model_misses(tmp_path):
    # The passive joint of the true arm has viscous friction near the grid's top (0.0475 N
    # m s/rad); the model has none. Re-plans with the identified friction, and the
    # controller compensating it, land the arm (measured 2e-4 rad); without, it misses
    # by 0.38 rad.
    case = paper_case("sim1_pp")
    config = replace(case.config, friction=Friction(b2=0.0475))
    plan = plan_experiment(case.config)
    ends = {}
    for identify in (False, True):
        # Identifying it is the default.
        settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=case.tau_bound,
                                  **({} if identify else {"friction": False}))
        run = simulate(replace(config, replan=settings), plan, "native")
        ends[identify] = np.abs(run.state[-1, :2] - np.array(plan.qd)).max()
        if identify:
            assert run.replans[-1]["friction"] == pytest.approx([0.0, 0.0475, 0.0, 0.0],
                                                                abs=1e-6)
            # To the identities' accuracy over a whole closed-loop run (measured 1e-5).
            assert run.estimate["friction"]["b2"] == pytest.approx(0.0475, rel=1e-4)
            # The log's /ptlum/replan topic carries the friction each re-plan used.
            from ptlum.experiments.logs import read_run_log
            from ptlum.experiments.run import open_run_log

            with open_run_log(tmp_path / "log.mcap", config, plan, "native") as writer:
                for event in run.replans:
                    writer.channels.log_replan(event)
            logged = read_run_log(tmp_path / "log.mcap").replans
            assert [r["b2"] for r in logged] == [e["friction"][1] for e in run.replans]
            assert np.abs(run.state[-1, 2:]).max() < 1e-2
    assert ends[True] < 1e-2 < 0.1 < ends[False]


def test_the_acrobot_lands_with_its_active_elbow_s_friction_identified():
    # sim1_pa with viscous friction on the driven elbow (b2 = 0.04 N m s/rad; p1 is still
    # conserved, so q1 still stops on the true arm's reachable curve). By default the
    # friction is identified and the arm lands (measured 4e-5 rad, b2 to 1e-6); without,
    # it misses by 0.35 rad.
    from ptlum.planner import acrobot_passive_at_rest
    from ptlum.smc.replan import DEFAULT_REPLAN_FRACTIONS

    case = paper_case("sim1_pa")
    config = replace(case.config, friction=Friction(b2=0.04))
    plan = plan_experiment(case.config)
    target = [acrobot_passive_at_rest(config.params, config.q0, plan.qd[1]), plan.qd[1]]
    settings = ReplanSettings(times=tuple(config.tf * f for f in DEFAULT_REPLAN_FRACTIONS),
                              tau_max=case.tau_bound)
    identified = simulate(replace(config, replan=settings), plan, "native")
    assert identified.replans[-1]["friction"] == pytest.approx([0.0, 0.04, 0.0, 0.0],
                                                               abs=1e-5)
    assert np.abs(identified.state[-1, :2] - target).max() < 1e-3
    assert np.abs(identified.state[-1, 2:]).max() < 1e-3
    blind = simulate(replace(config, replan=replace(settings, friction=False)), plan,
                     "native")
    assert np.abs(blind.state[-1, :2] - target).max() > 0.1


def test_friction_the_fit_leaves_on_an_arm_without_any_is_not_planned_for():
    # On a frictionless arm the seven-parameter fit leaves 1e-8-2e-6 in the friction
    # coefficients (the identities' integration error); below 1e-5 they are taken as 0,
    # so the re-plans plan for no friction (a Coulomb coefficient on the passive joint,
    # however small, makes the planner's kernel shorten its steps at every velocity
    # reversal). A real coefficient is kept.
    case = paper_case("sim1_pp")
    plan = plan_experiment(case.config)
    settings = ReplanSettings(times=(0.5, 1.0, 1.5), tau_max=case.tau_bound, friction=True,
                              recovery=False)
    config = replace(case.config, simulation=SimulationSpec(2.0, 1e-3))
    clean = simulate(replace(config, replan=settings), plan, "native")
    assert [e["friction"] for e in clean.replans] == [[0.0, 0.0, 0.0, 0.0]] * 3
    rough = simulate(replace(config, replan=settings, friction=Friction(cf2=0.01)), plan,
                     "native")
    for event in rough.replans:
        assert event["friction"][:3] == [0.0, 0.0, 0.0]
        assert event["friction"][3] == pytest.approx(0.01, rel=1e-3)
