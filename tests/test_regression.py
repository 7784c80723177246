"""The paper's claims, per case and per plant, read back from each run's log.

Every case is planned once (fixed seed) and run on the native plant and the
Co-Simulation FMU; Model Exchange runs one Pendubot and one Acrobot case.
"""

from dataclasses import replace

import numpy as np
import pytest

from ptlum.experiments.config import load_config
from ptlum.experiments.cosim import continuous_response
from ptlum.experiments.logs import read_run_log
from ptlum.experiments.paper import case_names, paper_case, paper_config
from ptlum.experiments.planning import plan_experiment as plan
from ptlum.experiments.run import run_experiment, simulate
from ptlum.smc import controller_system, reference_from_plan

CASES = list(case_names())
ME_CASES = ["sim1_pp", "sim1_pa"]
RUNS = [(c, "native") for c in CASES] + [(c, "fmu-cs") for c in CASES] \
    + [(c, "fmu-me") for c in ME_CASES]


@pytest.fixture(scope="module")
def configs():
    return {name: load_config(paper_config(name)) for name in CASES}


@pytest.fixture(scope="module")
def plans(configs):
    return {name: plan(config) for name, config in configs.items()}


@pytest.fixture(scope="module")
def runs(configs, plans, tmp_path_factory):
    """(case, plant) -> (outcome, log read back from disk)."""
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for name, implementation in RUNS:
        outcome = run_experiment(configs[name], implementation, plans[name],
                                 root / f"{name}-{implementation}", continuous=False,
                                 figure=False)
        out[name, implementation] = outcome, read_run_log(outcome.files["log"])
    return out


@pytest.mark.parametrize(("name", "implementation"), RUNS)
def test_reaches_target_at_tf_and_holds(runs, name, implementation):
    _, log = runs[name, implementation]
    target = np.asarray(log.target)
    k_tf = int(np.argmin(np.abs(log.time - log.tf)))
    assert log.time[k_tf] == pytest.approx(3.0)
    for k in (k_tf, -1):  # at tf and at the end of the run (t = 5 s)
        q, dq = log.state[k, :2], log.state[k, 2:]
        assert np.all(np.abs(q - target) <= 2e-3), (log.time[k], q - target)
        assert np.all(np.abs(dq) <= 1e-2), (log.time[k], dq)


@pytest.mark.parametrize(("name", "implementation"), RUNS)
def test_torque_within_paper_bound_and_passive_torque_zero(runs, name, implementation):
    outcome, log = runs[name, implementation]
    system = outcome.config.system
    tau = log.tau
    assert np.max(np.abs(tau[:, system.active])) <= paper_case(name).tau_bound
    assert np.all(tau[:, system.passive] == 0.0)
    assert outcome.summary["peak_abs_tau"] == np.max(np.abs(tau), axis=0).tolist()


@pytest.mark.parametrize("name", CASES)
def test_native_and_fmu_cs_agree(runs, name):
    # The same RK4 stepping in C and in Python: equal to rounding.
    _, native = runs[name, "native"]
    _, fmu_cs = runs[name, "fmu-cs"]
    assert np.max(np.abs(native.state - fmu_cs.state)) <= 1e-9
    assert np.max(np.abs(native.tau - fmu_cs.tau)) <= 1e-9


@pytest.mark.parametrize("name", ME_CASES)
def test_fmu_me_agrees_with_native(runs, name):
    # CVODE at rtol 1e-12 against RK4 at 1 ms: both far more accurate than 1e-4.
    _, native = runs[name, "native"]
    _, fmu_me = runs[name, "fmu-me"]
    assert np.max(np.abs(native.state - fmu_me.state)) <= 1e-4


@pytest.mark.parametrize("name", ["sim1_pp", "sim3_pa"])
def test_cosimulation_converges_to_the_continuous_loop(configs, plans, name):
    # Holding the torque over a step h delays the control by h/2 on average: a
    # first-order error (RK4 inside the step is O(h^4), negligible). So halving
    # the step halves the difference to the continuous loop, up to a relative
    # correction of order h * lam, where lam = phi + eps/zeta (~130 1/s) is the
    # rate of the reaching law inside its boundary layer: the fastest dynamics
    # the hold disturbs. Predict the difference at h from a run at h/2 and allow
    # 2 h lam (~0.26) either way; the difference must also stay a few mrad, which
    # is what the terminal-state claims can afford.
    config, plan_ = configs[name], plans[name]
    controller = controller_system(config.system, config.params, config.gains)
    reference = reference_from_plan(plan_)
    h = config.simulation.step
    lam = config.gains.phi + config.gains.eps / config.gains.zeta
    differences = {}
    for step in (h, h / 2):
        stepped = replace(config, simulation=replace(config.simulation, step=step))
        run = simulate(stepped, plan_, "native")
        continuous = continuous_response(config.system, config.params, controller, reference,
                                         config.q0, run.time)
        differences[step] = np.max(np.abs(continuous - run.state))
    predicted = 2 * differences[h / 2]
    assert differences[h] == pytest.approx(predicted, rel=2 * h * lam)
    assert differences[h] <= 1e-2


def test_summary_reports_the_continuous_difference(configs, plans, tmp_path):
    outcome = run_experiment(configs["sim3_pa"], "native", plans["sim3_pa"], tmp_path,
                             figure=False)
    worst = max(outcome.summary["continuous_reference_max_abs_diff"])
    assert 0.0 < worst <= 1e-2
