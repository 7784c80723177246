"""Planning the paper's cases, the plan file, limits and the Acrobot's reachability."""

import json
import math

import numpy as np
import pytest

from ptlum.errors import SimulationError, UsageError
from ptlum.experiments.config import load_config
from ptlum.experiments.paper import case_names, paper_case, paper_config
from ptlum.experiments.planning import plan_experiment
from ptlum.planner import (
    PlanningError,
    Task,
    UnreachableTargetError,
    acrobot_passive_at_rest,
    kernel,
    load_plan,
    plan_task,
    save_plan,
)
from ptlum.plant import dynamics


@pytest.fixture(scope="module")
def paper_plans():
    return {name: plan_experiment(load_config(paper_config(name))) for name in case_names()}


@pytest.mark.parametrize("name", list(case_names()))
def test_every_paper_case_plans_below_1e6_within_its_bound(paper_plans, name):
    result = paper_plans[name]
    case = paper_case(name)
    assert result.fitness <= 1e-6
    assert result.peak_abs_tau_a <= case.tau_bound
    assert max(abs(r) for r in result.residuals) <= result.fitness
    # Replaying the plan by inverse dynamics reproduces the reported peak torque, and
    # the plant's own forward dynamics under that torque keeps the passive joint free.
    motion = result.trajectory(kernel.reference_times(result.p, result.tf))
    tau = dynamics.inverse_dynamics(case.params, motion.q, motion.dq, motion.ddq)
    assert np.abs(tau[:, case.system.active]).max() == pytest.approx(result.peak_abs_tau_a,
                                                                     rel=1e-9)
    assert np.abs(tau[:, case.system.passive]).max() < 1e-9
    assert np.allclose(motion.q[-1], result.qd, atol=1e-6)
    assert result.peak_abs_dq == pytest.approx(np.abs(motion.dq).max(axis=0).tolist())


def test_acrobot_plans_record_the_requested_target(paper_plans):
    result = paper_plans["sim3_pa"]
    assert result.qd_requested == [0.8, -0.52]
    assert result.qd[1] == -0.52
    assert result.qd[0] == pytest.approx(
        acrobot_passive_at_rest(paper_case("sim3_pa").params, (0.36, 0.92), -0.52), abs=1e-12)


def test_plan_file_round_trip(paper_plans, tmp_path):
    result = paper_plans["sim1_pp"]
    path = save_plan(result, tmp_path / "plan.json")
    data = json.loads(path.read_text())
    for key in ("system", "plant", "tf", "q0", "qd", "rho", "beta", "fitness", "residuals",
                "method", "seed", "evaluations", "wall_s", "peak_abs_tau_a", "peak_abs_dq",
                "history"):
        assert key in data
    assert load_plan(path) == result
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]  # no temporary left


def _corrupt(tmp_path, result, change):
    data = result.to_dict()
    change(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(("change", "culprit"), [
    (lambda d: d.pop("beta"), "'beta'"),
    (lambda d: d.update(beta=[0.0] * 5), "'beta'"),
    (lambda d: d.update(rho=[0.1, 0.1, "x"]), "'rho'"),
    (lambda d: d.update(rho=[2.9, 0.1, 0.1]), r"'rho'\[0\]"),
    (lambda d: d.update(system="scara"), "'system'"),
    (lambda d: d.update(plant={"m1": 1.0}), "'plant'"),
    (lambda d: d.update(tf=-3.0), "'tf'"),
    (lambda d: d.update(fitness=math.nan), "'fitness'"),
    (lambda d: d.update(seed=True), "'seed'"),
    (lambda d: d.update(method="annealing"), "'method'"),
    (lambda d: d.update(extra=1), "'extra'"),
    (lambda d: d.update(version=99), "'version'"),
])
def test_malformed_plan_files_name_the_field(paper_plans, tmp_path, change, culprit):
    path = _corrupt(tmp_path, paper_plans["sim1_pp"], change)
    with pytest.raises(UsageError, match=culprit):
        load_plan(path)


def test_unreadable_plan_files(tmp_path):
    with pytest.raises(UsageError, match="cannot read"):
        load_plan(tmp_path / "absent.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(UsageError, match="not valid JSON"):
        load_plan(tmp_path / "bad.json")


def test_impossible_torque_bound_fails_cleanly():
    task = paper_case("sim1_pp").task
    with pytest.raises(PlanningError, match=r"tau_max = 0\.001 N m") as caught:
        plan_task(task, tau_max=1e-3, settings={"starts": 4})
    assert isinstance(caught.value, SimulationError)


def test_velocity_bound_is_held():
    task = paper_case("sim2_pp").task
    result = plan_task(task, dq_max=4.0, tau_max=15.0)
    assert max(result.peak_abs_dq) <= 4.0 and result.fitness <= 1e-6


def test_unreachable_acrobot_target_is_refused_with_the_nearest_q1d():
    case = paper_case("sim1_pa")
    task = case.task
    reachable = acrobot_passive_at_rest(case.params, case.q0, case.qd[1])
    with pytest.raises(UnreachableTargetError, match=f"{reachable:.9f}"):
        plan_task(task)
    # far off: the message also offers the whole turn of q2 that comes nearest
    far = Task(case.system, case.params, case.q0, (reachable + 0.8, case.qd[1]), case.tf)
    with pytest.raises(UnreachableTargetError, match="whole turn"):
        plan_task(far)


def test_holonomy_matches_a_planned_acrobot_motion(paper_plans):
    result = paper_plans["sim1_pa"]
    motion = result.trajectory(np.linspace(0.0, 3.0, 5))
    for q1, q2 in motion.q:
        assert q1 == pytest.approx(acrobot_passive_at_rest(result.task.params, (0, 0), q2),
                                   abs=1e-9)


def test_same_seed_same_plan():
    task = paper_case("sim3_pp").task
    first, again = plan_task(task, seed=3), plan_task(task, seed=3)
    assert first.rho == again.rho and first.beta == again.beta
    assert first.evaluations == again.evaluations and first.history == again.history


@pytest.mark.parametrize("field", ["seed", "fitness", "residuals"])
def test_a_number_beyond_the_doubles_is_one_line(paper_plans, tmp_path, field):
    data = paper_plans["sim1_pp"].to_dict()
    data[field] = [10**400] * 3 if field == "residuals" else 10**400
    if field == "seed":
        data["plant"]["m1"] = 10**400          # an int no double can hold
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(data))
    with pytest.raises(UsageError, match="must be"):
        load_plan(path)
