"""The Python API's conventions: factories take (system, params, ...), and a mixed-up
call says which argument is wrong; the closed loop as one python-control system."""

from __future__ import annotations

import json
import warnings

import control
import numpy as np
import pytest

from ptlum.experiments.cosim import cosimulate
from ptlum.experiments.paper import paper_case
from ptlum.experiments.planning import plan_experiment
from ptlum.fmu import FMUPlantCS, make_plant
from ptlum.planner import Task, load_plan, plan_text
from ptlum.plant import NativePlant, plant_system
from ptlum.smc import (
    SMCGains,
    closed_loop_system,
    controller_system,
    reference_from_plan,
    sliding_mode_control,
)

CASE = paper_case("sim1_pp")
S, P, G = CASE.system, CASE.params, CASE.gains


@pytest.mark.parametrize(("factory", "call", "argument"), [
    ("NativePlant", lambda: NativePlant(P, S), "system"),
    ("plant_system", lambda: plant_system(P, S), "system"),
    ("make_plant", lambda: make_plant(P, S), "system"),
    ("FMUPlantCS", lambda: FMUPlantCS(P, S), "system"),
    ("Task", lambda: Task(P, S, CASE.q0, CASE.qd, 3.0), "system"),
    ("controller_system", lambda: controller_system(S, G, P), "model"),
    ("controller_system", lambda: controller_system(G, S, P), "system"),
    ("sliding_mode_control", lambda: sliding_mode_control(S, G, P, np.zeros(4), np.zeros(3)),
     "model"),
    ("NativePlant", lambda: NativePlant(S, "pendubot"), "params"),
])
def test_a_mixed_up_call_names_the_argument(factory, call, argument):
    with pytest.raises(TypeError, match=rf"^{factory}: argument '{argument}' must be"):
        call()


def test_the_convention_is_system_then_params_everywhere():
    plant = NativePlant("pendubot", P)
    loop = cosimulate(plant, controller_system("pendubot", P, G),
                      reference_from_plan(plan_experiment(CASE.config)), CASE.q0, duration=0.1)
    with make_plant(S, P, "fmu-cs") as fmu:
        again = cosimulate(fmu, controller_system(S, P, G),
                           reference_from_plan(plan_experiment(CASE.config)), CASE.q0,
                           duration=0.1)
    assert np.array_equal(loop.state, again.state)     # the native and FMU twins agree


def test_smc_gains_refuse_what_no_controller_can_use():
    with pytest.raises(ValueError, match="SMCGains.mu must be a finite number > 0"):
        SMCGains(0.0, 1.0, 1.0, 0.01)
    with pytest.raises(ValueError, match="SMCGains.eps must be a finite number >= 0"):
        SMCGains(0.2, 1.0, -1.0, 0.01)
    assert SMCGains(0.2, 1.0, 0.0, 0.01).eps == 0.0


def test_closed_loop_system_wires_everything_and_warns_about_nothing():
    plan = plan_experiment(CASE.config)
    with warnings.catch_warnings():
        warnings.simplefilter("error")           # python-control warns about dangling signals
        loop = closed_loop_system(plant_system(S, P), controller_system(S, P, G),
                                  reference_from_plan(plan))
        time = np.linspace(0.0, 3.0, 301)
        response = control.input_output_response(
            loop, time, 0.0, [*CASE.q0, 0.0, 0.0], solve_ivp_method="DOP853",
            solve_ivp_kwargs={"rtol": 1e-9, "atol": 1e-11})
    assert loop.ninputs == 0 and loop.nstates == 4
    assert loop.output_labels == ["q1", "q2", "dq1", "dq2", "tau1", "tau2", "S", "e", "de"]
    final = response.outputs[:, -1]
    # The continuous loop lands the arm like the co-simulation does (both joints, 2 mrad).
    assert np.all(np.abs(final[:2] - np.asarray(plan.qd)) < 2e-3)
    assert np.all(response.outputs[5] == 0.0)                 # the passive torque


_VERSION_3_FIELDS = ("objective", "objective_value", "orders", "min_ramp", "beta_max",
                     "optimum_converged", "optimum_message")


@pytest.mark.parametrize("version", [1, 2])
def test_older_plan_files_still_load(tmp_path, version):
    plan = plan_experiment(CASE.config)
    data = json.loads(plan_text(plan))
    assert data["version"] == 3 and data["converged"] is True and data["orders"] == 3
    for key in _VERSION_3_FIELDS + (("converged", "tolerance") if version == 1 else ()):
        del data[key]
    data["version"] = version
    path = tmp_path / "old.json"
    path.write_text(json.dumps(data))
    old = load_plan(path)
    # An old file is a plan of the paper's family that lands, read back unchanged.
    assert old.converged is True and np.array_equal(old.p, plan.p)
    assert (old.objective, old.orders, old.min_ramp, old.beta_max) == ("land", 3, 0.25, 4.0)
    assert old.tolerance == (None if version == 1 else plan.tolerance)
