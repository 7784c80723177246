"""Closed-loop reaching: a supervisor identifies the arm online and re-plans from the
measured state, so that a plant unlike the model still lands where the open loop misses."""

import json
from dataclasses import replace

import numpy as np
import pytest

from ptlum.experiments import cli
from ptlum.experiments.config.experiment import SimulationSpec
from ptlum.experiments.paper import paper_case, paper_config
from ptlum.experiments.planning import plan_experiment
from ptlum.experiments.run import simulate
from ptlum.planner import acrobot_passive_at_rest
from ptlum.plant import PlantParams
from ptlum.plant.dynamics import inertia_coefficients
from ptlum.plant.friction import Friction
from ptlum.smc.replan import (
    ACROBOT_SEARCH_STARTS,
    REPLAN_SEARCH_STARTS,
    SUPERVISOR_OUTPUTS,
    ReplanSettings,
    supervisor_system,
)

# sim1_pp's arm with every parameter 4-8 % off the model.
TRUE_ARM = {"m1": 0.215, "m2": 0.46, "L1": 0.53, "L2": 0.77, "J1": 0.0045, "J2": 0.0250}


def _config(tmp_path, passive: str, extra: str = "") -> str:
    text = paper_config("sim1_pp").read_text()
    model = "\n".join(f"{key} = {value}" for key, value in
                      paper_case("sim1_pp").params.as_dict().items())
    for key, value in TRUE_ARM.items():
        text = text.replace(f"\n{key} = ", f"\n{key} = {value} #", 1)
    text = text.replace("[task]", f"[model]\n{model}\n\n[task]", 1)
    text = text.replace("zeta = 0.01", f'zeta = 0.01\npassive = "{passive}"\n{extra}', 1)
    path = tmp_path / f"{passive}.toml"
    path.write_text(text)
    return str(path)


def _run(tmp_path, passive: str, extra: str = "") -> dict:
    out = tmp_path / f"run-{passive}"
    assert cli.main(["run", _config(tmp_path, passive, extra), "--out", str(out),
                     "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    summary["log"] = out / "log.mcap"
    return summary


def _off(summary: dict) -> tuple[float, float]:
    final, target = summary["final"], summary["target"]
    return (max(abs(final["q1"] - target[0]), abs(final["q2"] - target[1])),
            max(abs(final["dq1"]), abs(final["dq2"])))


def test_a_perturbed_arm_is_reached_by_replan_and_missed_open_loop(tmp_path, capsys):
    open_loop, replanned = _run(tmp_path, "open-loop"), _run(tmp_path, "replan")
    # Open loop the passive joint ends 0.4 rad off; re-planning lands it (the issue's
    # success: each joint within 1e-2 rad, each velocity within 1e-2 rad/s, at 5 s;
    # measured 8e-4 rad and 3e-4 rad/s).
    assert _off(open_loop)[0] > 0.1
    angle, speed = _off(replanned)
    assert angle < 1e-2 and speed < 1e-2
    assert replanned["peak_abs_tau"][0] <= 3.0 + 1e-9          # the plan's tau_max
    assert replanned["passive"] == "replan" and open_loop["passive"] == "open-loop"
    events = replanned["replans"]
    assert [event["t"] for event in events] == pytest.approx([0.5, 1.0, 1.5, 2.0])
    # Re-plans keep 15 % of tau_max for the controller (ReplanSettings.torque_margin).
    assert all(event["accepted"] and event["predicted_peak"] <= 0.85 * 3.0 + 1e-9
               for event in events)
    assert all(0.0 < event["compute_s"] < 5.0 for event in events)
    # The log holds the same re-plans, on /ptlum/replan, in time order with the steps.
    from ptlum.experiments.logs import read_run_log

    logged = read_run_log(replanned["log"]).replans
    assert [(r["t"], r["accepted"], r["reason"], r["windowed"]) for r in logged] == \
        [(e["t"], e["accepted"], e["reason"], False) for e in events]
    assert [r["theta_a"] for r in logged] == [e["theta"][0] for e in events]
    assert [r["delay"] for r in logged] == [e["delay"] for e in events] == [0.0] * 4
    assert read_run_log(open_loop["log"]).replans == []
    # The controller ends with the true arm's base parameters.
    true = inertia_coefficients(PlantParams(**TRUE_ARM))
    assert replanned["estimate"]["identified"]
    assert replanned["estimate"]["theta"] == pytest.approx(true, rel=1e-3)


def test_the_acrobot_lands_q2_and_the_q1_the_true_arm_can_reach():
    case = paper_case("sim1_pa")
    config, arm = case.config, case.params
    true = replace(arm, m2=0.9 * arm.m2, L1=1.08 * arm.L1, J2=1.1 * arm.J2)
    plan = plan_experiment(config)
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=case.tau_bound)
    run = simulate(replace(config, replan=settings), plan, "native", plant_params=true)
    reachable = acrobot_passive_at_rest(true, config.q0, plan.qd[1])
    assert abs(reachable - plan.qd[0]) > 0.05          # the model's q1d is out of reach
    final = run.state[-1]
    assert abs(final[1] - plan.qd[1]) < 1e-3 and abs(final[0] - reachable) < 1e-3
    assert all(event["accepted"] for event in run.replans)
    # The identified arm's reachable q1, to the identities' accuracy: 1.3e-6 with the
    # seven unknowns of the default (friction identified, none found), 4.9e-7 without.
    assert run.replans[-1]["target"][0] == pytest.approx(reachable, abs=3e-6)


def test_a_replan_too_late_for_the_family_is_refused_and_the_run_goes_on():
    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    run = simulate(replace(config, replan=ReplanSettings(times=(2.6,), tau_max=3.0)), plan,
                   "native")
    (event,) = run.replans
    assert not event["accepted"] and "shorter than the family's shortest" in event["reason"]
    # The first motion is kept: on the model itself it lands as the open loop does.
    assert np.abs(run.state[-1, :2] - np.array(plan.qd)).max() < 2e-3


def test_the_supervisor_is_a_discrete_time_python_control_system():
    case = paper_case("sim1_pp")
    plan = plan_experiment(case.config)
    supervisor = supervisor_system(case.task, plan.p, ReplanSettings(times=(1.0,)), 1e-3)
    assert supervisor.isdtime() and supervisor.dt == 1e-3
    assert [supervisor.output_labels[i] for i in range(supervisor.noutputs)] == \
        list(SUPERVISOR_OUTPUTS)
    y = supervisor.output(0.0, supervisor.initial_state, np.zeros(6))
    identified = list(SUPERVISOR_OUTPUTS).index("identified")
    assert y[0] == case.q0[0] and y[1] == 0.0 and y[identified] == 0.0   # at rest, nominal


@pytest.mark.parametrize(("extra", "culprit"), [
    ('replan_times = [2.0, 1.0]', "controller.replan_times must be increasing"),
    ('replan_times = [3.5]', "inside (0, task.tf = 3)"),
    ('estimator_error = 0.0', "controller.estimator_error"),
    ('recovery_time = 0.0', "controller.recovery_time"),
    ('observer = "yes"', "controller.observer"),
    ('identity_window = -0.5', "controller.identity_window"),
    ('identity_window = inf', "controller.identity_window"),
    ('max_delay = -0.01', "controller.max_delay"),
    ('recovery_tolerance = [5e-3, 0.0]', "controller.recovery_tolerance[1]"),
    ('recovery_tolerance = [5e-3]', "controller.recovery_tolerance"),
    ('lost_velocity = -1.0', "controller.lost_velocity"),
    ('stop_when_lost = 1', "controller.stop_when_lost"),
    ('recovery_replans = [0.6, 0.3]', "controller.recovery_replans must be increasing"),
    ('recovery_replans = [1.0]', "controller.recovery_replans must be increasing"),
    ('recovery_replans = 0.5', "controller.recovery_replans"),
])
def test_bad_replan_keys_exit_2_naming_them(tmp_path, capsys, extra, culprit):
    status = cli.main(["run", _config(tmp_path, "replan", extra), "--out",
                       str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2 and culprit in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


@pytest.mark.parametrize(("edit", "culprit"), [
    (lambda text: text.replace('passive = "open-loop"', 'passive = "closed"'),
     "controller.passive"),
    (lambda text: text.replace('passive = "open-loop"',
                               'passive = "open-loop"\nreplan_times = [1.0]'),
     'controller.replan_times applies to controller.passive = "replan"'),
    (lambda text: text.replace("[model]\n", "[model]\nm3 = 1.0\n"), "model.m3"),
    (lambda text: text.replace('passive = "open-loop"',
                               'passive = "open-loop"\nrecovery = true'),
     'controller.recovery applies to controller.passive = "replan"'),
    (lambda text: text.replace('passive = "open-loop"',
                               'passive = "open-loop"\nidentity_window = 0.5'),
     'controller.identity_window applies to controller.passive = "replan"'),
])
def test_bad_passive_and_model_keys_exit_2_naming_them(tmp_path, capsys, edit, culprit):
    path = tmp_path / "c.toml"
    path.write_text(edit(open(_config(tmp_path, "open-loop")).read()))
    status = cli.main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2 and culprit in err and "Traceback" not in err


def test_imperfections_reach_the_controller_and_the_record_keeps_the_truth(tmp_path):
    # 1 mrad of angle noise: the controller sees it (the torque differs from a clean
    # run's), the record does not (its angles stay smooth: a second difference of a
    # 1 ms sampled motion is ~1e-6 rad, noise would make it ~1e-3).
    clean = _run(tmp_path, "open-loop")
    out = tmp_path / "noisy"
    path = _config(tmp_path, "open-loop")
    with open(path, "a") as config:
        config.write("\n[imperfections]\nq_noise = 1e-3\nseed = 1\n")
    assert cli.main(["run", path, "--out", str(out), "--quiet", "--no-continuous"]) == 0
    from ptlum.experiments.logs import read_run_log

    log = read_run_log(out / "log.mcap")
    assert np.abs(np.diff(log.state[:, :2], 2, axis=0)).max() < 1e-4
    noisy = json.loads((out / "summary.json").read_text())
    assert noisy["peak_abs_tau"][0] != clean["peak_abs_tau"][0]


def test_a_bad_imperfection_exits_2_naming_it(tmp_path, capsys):
    path = _config(tmp_path, "open-loop")
    with open(path, "a") as config:
        config.write("\n[imperfections]\npulses = [[3, 1.0, 0.05, 0.2]]\n")
    assert cli.main(["run", path, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "imperfections.pulses[0]: joint must be 1 or 2" in err and "Traceback" not in err


def test_a_push_at_rest_is_recovered_from():
    """A push on the passive joint at rest, after the landing (0.05 N m, sigma 0.05 s at
    5.6 s): without recovery the passive joint coasts away (0.14 rad off at 8 s); with it,
    the check at rest sees the observer's estimate leave the line fitted at rest and plans
    a new motion from the moving state (measured: 1.2e-4 rad, 1.7e-4 rad/s at 8 s). Half
    way through it the passive joint follows that motion (3e-5 rad off, no noise): the
    mid-course re-plan keeps it."""
    from ptlum.plant.imperfect import Imperfections, Pulse

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=3.0, recovery=False)
    config = replace(config, simulation=SimulationSpec(8.0, 1e-3),
                     imperfections=Imperfections(pulses=(Pulse(2, 5.6, 0.05, 0.05),)))
    target = np.array(plan.qd)
    missed = simulate(replace(config, replan=settings), plan)
    assert np.abs(missed.state[-1, :2] - target).max() > 0.1
    # The Pendubot's default.
    recovered = simulate(replace(config, replan=replace(settings, recovery=None)), plan)
    events = [e for e in recovered.replans if e["reason"].startswith("passive joint off")]
    assert events and events[0]["t"] > settings.times[-1] and events[0]["accepted"]
    assert len(events) <= settings.max_recoveries
    midway = [e for e in recovered.replans if "mid-course" in e["reason"]]
    assert midway and not midway[0]["accepted"] and "on track" in midway[0]["reason"]
    assert midway[0]["t"] == pytest.approx(events[0]["t"] + 0.5 * settings.recovery_time)
    assert np.abs(recovered.state[-1, :2] - target).max() < 1e-2
    assert np.abs(recovered.state[-1, 2:]).max() < 1e-2


@pytest.fixture(scope="module")
def lost_runs():
    """sim1_pp, its elbow pushed early in the motion (0.74 N m, sigma 0.077 s at 0.16 s,
    like the robustness benchmark's profile 4): no re-plan from 0.5 s on finds a motion
    within the bound. Run with and without stop_when_lost, to 1.9 s, the brake off: the
    stop of the active joint is what these tests are about (the brake's:
    test_a_push_that_sets_the_elbow_coasting_is_braked)."""
    from ptlum.plant.imperfect import Imperfections, Pulse

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=3.0, brake=False)
    config = replace(config, simulation=SimulationSpec(1.9, 1e-3),
                     imperfections=Imperfections(pulses=(Pulse(2, 0.16, 0.077, 0.74),)))
    return {stop: simulate(replace(config, replan=replace(settings, stop_when_lost=stop)),
                           plan) for stop in (True, False)}


def test_a_lost_motion_is_stopped_and_the_passive_joint_coasts(lost_runs, tmp_path):
    """The re-plan at 0.5 s finds nothing, the elbow 0.46 rad and 1.2 rad/s off its
    motion: the active joint is brought to rest within the margin, and then the elbow
    coasts. With the shoulder at rest the elbow's equation reads m22 ddq2 = 0 (its
    coupling term is b sin(q2) dq1^2), so its velocity stays what the stop left it
    (measured: constant to 1e-6 rad/s, the shoulder within 1e-4 rad/s of rest); 1e-2
    leaves room for the controller's boundary layer. Tracking the motion on instead
    spins the elbow up to 15 rad/s at 24 N m (tau_max 3 N m)."""
    stopped, tracked = lost_runs[True], lost_runs[False]
    first = stopped.replans[0]
    assert not first["accepted"] and "the active joint stopped" in first["reason"]
    assert 0 < first["stopped"] <= 2.0 and first["predicted_peak"] <= 0.85 * 3.0
    t = stopped.time
    coasting = t >= first["t"] + first["stopped"] + 0.05
    assert np.abs(stopped.state[coasting, 2]).max() < 1e-2
    assert np.ptp(stopped.state[coasting, 3]) < 1e-2
    after = t >= first["t"]
    assert np.abs(stopped.tau[after, 0]).max() <= 3.0
    assert np.abs(tracked.tau[after, 0]).max() > 3.0
    assert np.abs(tracked.state[:, 3]).max() > 2 * np.abs(stopped.state[:, 3]).max()
    assert all(e["stopped"] is None for e in tracked.replans)
    # The log's /ptlum/replan topic says so too.
    from ptlum.experiments.logs import read_run_log
    from ptlum.experiments.run import open_run_log

    config = paper_case("sim1_pp").config
    with open_run_log(tmp_path / "log.mcap", config, plan_experiment(config),
                      "native") as writer:
        for event in stopped.replans:
            writer.channels.log_replan(event)
    logged = read_run_log(tmp_path / "log.mcap").replans
    assert [r.get("stopped") for r in logged] == [e["stopped"] for e in stopped.replans]


def test_recovery_and_the_stop_are_on_by_default_for_the_pendubot_only():
    default = ReplanSettings(times=(1.0,))
    assert default.recovery_for("pendubot") and not default.recovery_for("acrobot")
    assert default.stop_for("pendubot") and not default.stop_for("acrobot")
    for given in (True, False):
        chosen = ReplanSettings(times=(1.0,), stop_when_lost=given)
        assert chosen.stop_for("pendubot") is given and chosen.stop_for("acrobot") is given
    for given in (True, False):
        chosen = ReplanSettings(times=(1.0,), recovery=given)
        assert chosen.recovery_for("pendubot") is given
        assert chosen.recovery_for("acrobot") is given


def test_recoveries_at_rest_land_a_drift_that_sensor_noise_hides():
    """sim1_pp under sensor noise of 2.5 mrad and 0.025 rad/s (a level of the robustness
    benchmark): the last scheduled re-plan leaves the passive joint coasting at 2e-2
    rad/s, 0.11 rad off at 8 s. With recovery, the line fitted at rest gives the drift to
    about 1e-3 rad/s where one sample's noise is 0.025, and the two recoveries started
    from it land (measured: 2.2e-3 rad, 4.3e-4 rad/s at 8 s), with the recovery tolerance
    at 2e-3, the old default, so that the test holds the line's precision rather than the
    tolerance's (at the default 5e-3 it ends 7.1e-3 rad off). None starts
    after 8 - recovery_time = 6.5 s (the run's duration is its settle_by)."""
    from ptlum.plant.imperfect import Imperfections

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=3.0, recovery=False)
    config = replace(config, simulation=SimulationSpec(8.0, 1e-3),
                     imperfections=Imperfections(q_noise=2.5e-3, dq_noise=0.025, seed=3))
    target = np.array(plan.qd)
    coasting = simulate(replace(config, replan=settings), plan)
    assert np.abs(coasting.state[-1, :2] - target).max() > 3e-2
    recovered = simulate(replace(config, replan=replace(
        settings, recovery=True, recovery_tolerance=(2e-3, 2e-3))), plan)
    events = [e for e in recovered.replans if e["reason"].startswith("passive joint off")]
    assert events and all(e["t"] <= 8.0 - settings.recovery_time + 1e-9 for e in events)
    assert np.abs(recovered.state[-1, :2] - target).max() < 5e-3
    assert np.abs(recovered.state[-1, 2:]).max() < 1e-2


def _sim1_pp_under_torque_noise(level: float, seed: int):
    """sim1_pp's 8 s robustness run under torque noise of ``level`` N m (repeat ``seed``),
    with replan's gains: the config, its plan, the re-plan settings and the target."""
    from ptlum.plant.imperfect import Imperfections
    from ptlum.smc.replan import replan_gains

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    config = replace(config, simulation=SimulationSpec(8.0, 1e-3),
                     gains=replan_gains(config.gains, 1e-3),
                     imperfections=Imperfections(torque_noise=level, seed=seed))
    return (config, plan, ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=3.0),
            np.array(plan.qd))


def test_under_torque_noise_a_small_offset_at_rest_is_left_alone():
    """sim1_pp under torque noise of 0.24 N m (0.08 tau_max, a level of the robustness
    benchmark, repeat 9): the last scheduled motion leaves the passive joint at rest about
    2e-3 rad off. A recovery is a swing of about a radian, which under this noise can land
    worse than that: with the old tolerance of 2e-3 one starts at 6 s (2.1e-3 rad off,
    drifting 5.5e-4 rad/s) and ends 2.7e-2 rad off, moving at 2.2e-2 rad/s, after its
    mid-course re-plan (5.7e-2 and 5e-2 without one). Within the
    default RECOVERY_TOLERANCE the arm is left where it is and ends within the
    benchmark's 1e-2 (measured 3.1e-3 rad, 2.3e-3 rad/s)."""
    config, plan, settings, target = _sim1_pp_under_torque_noise(0.24, seed=9)
    left = simulate(replace(config, replan=settings), plan)
    assert not [e for e in left.replans if e["reason"].startswith("passive joint off")]
    assert np.abs(left.state[-1, :2] - target).max() < 1e-2
    assert np.abs(left.state[-1, 2:]).max() < 1e-2
    tight = simulate(replace(config, replan=replace(settings, recovery_tolerance=(2e-3, 2e-3))),
                     plan)
    assert [e for e in tight.replans if e["reason"].startswith("passive joint off")]
    assert np.abs(tight.state[-1, :2] - target).max() > 1e-2


def test_a_recovery_re_planned_mid_course_lands_what_torque_noise_moved():
    """sim1_pp under torque noise of 0.42 N m (0.14 tau_max, a level of the robustness
    benchmark, repeat 5). A recovery is a swing of about a radian, tracked through the
    noise: the first, from 3.5 s, lands 1.9e-2 rad off without a re-plan on the way, and
    the second, from 5.5 s, leaves the arm 6.7e-2 rad off and moving at 4.3e-2 rad/s at
    8 s. At half its time (the default recovery_replans) the passive joint is off its
    motion, so each is planned again from the measured moving state: the first lands
    6.2e-3 rad off and the run ends within the benchmark's 1e-2 (measured 7.4e-3 rad,
    4.0e-3 rad/s)."""
    from ptlum.smc.replan import RECOVERY_REPLANS

    config, plan, settings, target = _sim1_pp_under_torque_noise(0.42, seed=5)
    straight = simulate(replace(config, replan=replace(settings, recovery_replans=())), plan)
    assert not [e for e in straight.replans if "mid-course" in e["reason"]]
    assert np.abs(straight.state[-1, :2] - target).max() > 1e-2
    assert settings.recovery_replans == RECOVERY_REPLANS == (0.5,)
    replanned = simulate(replace(config, replan=settings), plan)
    starts = [e["t"] for e in replanned.replans if e["reason"].startswith("passive joint off")]
    midway = [e for e in replanned.replans if "mid-course" in e["reason"]]
    assert starts and len(midway) == len(starts) and all(e["accepted"] for e in midway)
    # Half of each recovery's 1.5 s (none needed the longer 2 s here).
    assert [e["t"] for e in midway] == pytest.approx(
        [t + 0.5 * settings.recovery_time for t in starts], abs=1e-9)
    assert np.abs(replanned.state[-1, :2] - target).max() < 1e-2
    assert np.abs(replanned.state[-1, 2:]).max() < 1e-2


@pytest.mark.parametrize(("change", "culprit"), [
    ({"max_recoveries": -1}, "max_recoveries"),
    ({"recovery_tolerance": (1e-3, -1.0)}, "recovery_tolerance"),
    ({"check_every": 0.0}, "check_every"),
    ({"settle_by": 0.0}, "settle_by"), ({"settle_by": float("inf")}, "settle_by"),
    ({"tolerance": (1e-3,)}, "tolerance"), ({"recovery_time": float("nan")}, "recovery_time"),
    ({"lost_velocity": 0.0}, "lost_velocity"), ({"lost_velocity": float("inf")},
                                                "lost_velocity"),
    ({"search_starts": -1}, "search_starts"), ({"search_starts": 2.5}, "search_starts"),
    ({"recovery_replans": (0.0,)}, "recovery_replans"),
    ({"recovery_replans": (0.5, 0.5)}, "recovery_replans"),
])
def test_bad_recovery_settings_are_refused(change, culprit):
    with pytest.raises(ValueError, match=culprit):
        ReplanSettings(times=(1.0,), **change)


def test_the_pendubot_refuses_a_search_without_polish():
    """search_starts = 0 is the Acrobot's projection without its polish; the Pendubot's
    search has no projection, so it is refused when the supervisor is built, not at every
    re-plan."""
    settings = ReplanSettings(times=(1.0,), search_starts=0)
    assert settings.search_starts_for("acrobot") == 0
    config = paper_case("sim1_pp").config
    with pytest.raises(ValueError, match="search_starts = 0"):
        simulate(replace(config, replan=settings), plan_experiment(config))


def test_a_motion_the_passive_joint_follows_is_kept():
    """An arm like the model, with sensor noise: with skip_on_track the scheduled
    re-plans find the passive joint on its plan and keep the motion (measured on sim2_pp's
    robustness grid: 4 of 4 repeats land at each noise level up to 1.5 mrad, against 0-2
    of 4 re-planning). The observer's estimate is trusted longer once the arm is
    identified, so its spread, and the threshold of 4 of them, is smaller: 2 or 3 of the
    4 are kept on seeds 0-2 (the first two before the estimate settles may re-plan)."""
    from ptlum.plant.imperfect import Imperfections

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=3.0, skip_on_track=True)
    noisy = replace(config, imperfections=Imperfections(q_noise=5e-4, dq_noise=5e-3, seed=0))
    kept = simulate(replace(noisy, replan=settings), plan)
    on_track = [e for e in kept.replans if not e["accepted"]]
    assert len(on_track) >= 2 and all(e["reason"].startswith("on track") for e in on_track)
    assert all(e["accepted"] for e in kept.replans if e not in on_track)
    assert np.abs(kept.state[-1, :2] - np.array(plan.qd)).max() < 1e-2
    # An arm unlike the model is off its plan by the first time, and is re-planned.
    off = simulate(replace(config, replan=settings), plan,
                   plant_params=PlantParams(**TRUE_ARM))
    assert off.replans[0]["accepted"]


@pytest.mark.parametrize(("peak", "taken"), [(2.8, True), (3.2, False)])
def test_a_plan_beyond_the_margin_is_taken_only_within_tau_max(monkeypatch, peak, taken):
    """A search that finds nothing within the margin (0.85 tau_max) but whose best plan
    lands within tau_max itself: the supervisor takes it rather than keep a motion that
    misses; beyond tau_max it keeps the motion. The search is stood in for by one that
    reports a landing plan with the given peak."""
    import ptlum.smc.replan as replan_module
    from ptlum.planner import PlanningError

    real = replan_module.plan_task

    def beyond_the_margin(task, **kwargs):
        plan = replace(real(task, **{**kwargs, "tau_max": None}), peak_abs_tau_a=peak)
        raise PlanningError(f"no plan within tau_max = {kwargs['tau_max']} N m", plan=plan)

    monkeypatch.setattr(replan_module, "plan_task", beyond_the_margin)
    config = paper_case("sim1_pp").config
    settings = ReplanSettings(times=(1.0,), tau_max=3.0, recovery=False)
    run = simulate(replace(config, replan=settings), plan_experiment(config),
                   plant_params=PlantParams(**TRUE_ARM))
    (event,) = run.replans
    assert event["accepted"] is taken
    if taken:
        assert event["reason"] == ("planned beyond the torque margin: peak 2.8 of "
                                   "tau_max = 3 N m")
        assert event["predicted_peak"] == 2.8
    else:
        assert event["reason"].startswith("no plan within tau_max = 2.55")


@pytest.mark.parametrize(("case", "given", "expected"), [
    ("sim1_pp", None, REPLAN_SEARCH_STARTS), ("sim1_pp", 3, 3),
    ("sim1_pa", None, ACROBOT_SEARCH_STARTS), ("sim1_pa", 2, 2)])
def test_a_replans_search_is_bounded(monkeypatch, case, given, expected):
    """Re-plans polish at most REPLAN_SEARCH_STARTS random starts after their warm ones
    (what bounds a re-plan's compute; the Acrobot's, of its projected points), or the
    configured number. With the defaults every re-plan lands on this arm."""
    import ptlum.smc.replan as replan_module

    real, handed = replan_module.plan_task, []

    def recording(task, **kwargs):
        handed.append(kwargs["settings"])
        return real(task, **kwargs)

    monkeypatch.setattr(replan_module, "plan_task", recording)
    config = paper_case(case).config
    settings = ReplanSettings(times=(0.5, 1.0), tau_max=paper_case(case).tau_bound,
                              search_starts=given)
    n = config.params
    arm = PlantParams(n.m1 * 1.05, n.m2 * 0.95, n.L1, n.L2 * 1.03, n.J1, n.J2 * 0.95)
    run = simulate(replace(config, replan=settings), plan_experiment(config),
                   plant_params=arm)
    assert handed == [{"starts": expected}] * 2
    if given is None:
        assert all(e["accepted"] for e in run.replans)
    else:
        # Three starts are too few here (measured: the first finds nothing within the
        # margin); a re-plan that finds nothing keeps the motion and says why.
        assert all(e["accepted"] or e["reason"].startswith("no plan within")
                   for e in run.replans)


def test_under_torque_noise_the_last_replan_takes_the_windowed_fit():
    """sim3_pp under 0.5 N m of torque noise the identifier is not told of: with
    identity_window the re-plans take the fit with an offset per window, recorded as
    windowed, and by the last re-plan it is the nearer one (measured at 2 s on seeds 0-1
    at 0.5 and 1 N m: 0.8-6.8 % against 4.4-12.1 % from the start). Either way the ratio
    b / d, all that the Pendubot's passive joint depends on, is within 1.4 %: the passive
    identity has no actuator in it."""
    from ptlum.plant.imperfect import Imperfections

    config = paper_case("sim3_pp").config
    plan = plan_experiment(config)
    true = np.array(inertia_coefficients(config.params))
    config = replace(config, simulation=SimulationSpec(3.0, 1e-3),
                     imperfections=Imperfections(torque_noise=0.5, seed=0))
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=25.0)
    errors = {}
    for window in (0.0, 0.5):
        run = simulate(replace(config, replan=replace(settings, identity_window=window)),
                       plan)
        last = run.replans[-1]
        assert last["identified"] and last["windowed"] == (window > 0)
        theta = np.array(last["theta"])
        errors[window] = np.abs(theta / true - 1.0).max()
        assert abs(theta[1] / theta[2] / (true[1] / true[2]) - 1.0) < 0.014
    assert errors[0.5] < 0.7 * errors[0.0]


def test_a_late_sensor_s_delay_is_found_and_predicted_across():
    """sim3_pp with its sensors 10 ms late (a level of the robustness benchmark, 8 s):
    without looking for the delay (max_delay = 0) the re-plans start from states 10 ms
    old and the passive joint coasts off at 5e-3 rad/s, 3e-2 rad off at 8 s. By default
    the identifier finds the 10 steps as the lag of the torque integrals that fits its
    identities, every re-plan records it, and the observer predicts across it: the arm
    lands (measured 7.4e-4 rad, 1.3e-4 rad/s) and the estimate is the true arm to 1e-4
    (measured 2e-6) where, paired with the torque of now, it is 2 % off."""
    from ptlum.plant.imperfect import Imperfections

    config = paper_case("sim3_pp").config
    plan = plan_experiment(config)
    true = np.array(inertia_coefficients(config.params))
    config = replace(config, simulation=SimulationSpec(8.0, 1e-3),
                     imperfections=Imperfections(delay=0.01))
    # Without recovery, which would correct some of the blind run's drift at rest.
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=25.0, recovery=False)
    target = np.array(plan.qd)
    blind = simulate(replace(config, replan=replace(settings, max_delay=0.0)), plan)
    assert np.abs(blind.state[-1, :2] - target).max() > 1e-2
    assert all(e["delay"] == 0.0 for e in blind.replans)
    found = simulate(replace(config, replan=settings), plan)
    assert [e["delay"] for e in found.replans] == pytest.approx([0.01] * 4)
    assert np.abs(found.state[-1, :2] - target).max() < 2e-3
    assert np.abs(found.state[-1, 2:]).max() < 1e-3
    assert np.abs(np.array(found.replans[-1]["theta"]) / true - 1.0).max() < 1e-4


@pytest.mark.parametrize("category", ["measurement_noise", "torque_noise"])
def test_noise_is_not_taken_for_a_delay(category):
    """Under the robustness benchmark's worst sensor noise (5 mrad, 0.05 rad/s) or
    torque noise (0.2 tau_b), with no delay: lags of 3-25 steps can fit the identities
    best, but none explains 99 % of the residual at lag 0, so no delay is taken."""
    from ptlum.plant.imperfect import Imperfections

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    imperfections = (Imperfections(q_noise=5e-3, dq_noise=5e-2, seed=0)
                     if category == "measurement_noise" else
                     Imperfections(torque_noise=0.6, seed=0))
    config = replace(config, simulation=SimulationSpec(3.0, 1e-3),
                     imperfections=imperfections)
    run = simulate(replace(config, replan=ReplanSettings(times=(0.5, 1.0, 1.5, 2.0),
                                                         tau_max=3.0)), plan)
    assert [e["delay"] for e in run.replans] == [0.0] * 4


def _held_run(imperfections, monkeypatch=None, halvings=None):
    """sim1_pp with replan, held at the deadbeat slope, 8 s, behind ``imperfections``."""
    from ptlum.smc import replan

    if halvings is not None:
        monkeypatch.setattr(replan, "_HOLD_HALVINGS", halvings)
    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    config = replace(config, simulation=SimulationSpec(8.0, 1e-3),
                     gains=replan.replan_gains(config.gains, 1e-3),
                     replan=ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=3.0),
                     imperfections=imperfections)
    return config, simulate(config, plan)


@pytest.mark.parametrize("k", [1.43, 1.81])
def test_an_overshooting_actuator_lowers_the_hold_until_the_loop_is_stable(k, monkeypatch):
    """An actuator that moves k > 1 of the way to its command each step: held at slope g /
    dt the loop at rest is z^2 - (2 - k - k g) z + (1 - k) = 0, stable only for
    g < (4 - 2 k) / k. At the deadbeat g = 1 it turns into a limit cycle at half the sample
    rate (kept by allowing no halving: the torque changes sign at every step of the last
    0.1 s, measured +-0.22 N m at k = 1.43, +-0.87 at 1.81); the supervisor halves the
    slope above phi until it is stable, the first power of 1/2 that is, and the arm lands
    at rest."""
    from ptlum.plant.imperfect import Imperfections

    config, run = _held_run(Imperfections(torque_response=k))
    gains = config.gains
    slopes = {0.5 ** n: (gains.phi + 0.5 ** n * (gains.hold - gains.phi)) * 1e-3
              for n in range(6)}
    stable = max(scale for scale, g in slopes.items() if g < (4 - 2 * k) / k)
    assert run.estimate["hold_scale"] == stable
    target = np.array(paper_case("sim1_pp").config.qd)
    assert np.abs(run.state[-1, :2] - target).max() < 1e-2
    assert np.abs(run.state[-1, 2:]).max() < 1e-3
    _, cycling = _held_run(Imperfections(torque_response=k), monkeypatch, halvings=0)
    for held, alternating in ((run, False), (cycling, True)):
        tau = held.tau[-100:, 0]
        assert bool(np.all(tau[1:] * tau[:-1] < 0)) is alternating


@pytest.mark.parametrize("noise", [{"torque_noise": 0.3}, {"q_noise": 1e-3, "dq_noise": 1e-2},
                                   {"torque_response": 1.0}])
def test_noise_does_not_lower_the_hold(noise):
    """The commanded torque's lag-1 correlation at rest is about 0 under torque noise and
    at most -0.5 under sensor noise, far from the limit cycle's -1: the hold keeps its
    slope."""
    from ptlum.plant.imperfect import Imperfections

    _, run = _held_run(Imperfections(seed=1, **noise))
    assert run.estimate["hold_scale"] == 1.0


@pytest.mark.parametrize("seed", [0, 1])
def test_under_sensor_noise_the_hold_follows_the_observer_s_velocity_gain(seed, monkeypatch):
    """sim3_pa, the lightest arm, under 1.5 mrad and 0.015 rad/s of sensor noise: the
    identified model's filter takes under 1 % of a velocity change at once, so the hold
    acts at the law's own slope, not the deadbeat one, which hands the estimate's error to
    the arm in full. The true velocities over the last 2 s jitter less (measured 0.17 and
    0.73 times the deadbeat hold's, forced by a velocity gain of 1)."""
    from ptlum.plant.imperfect import Imperfections
    from ptlum.smc import replan, routine

    config = paper_case("sim3_pa").config
    plan = plan_experiment(config)
    times = tuple(f * config.task.tf for f in replan.DEFAULT_REPLAN_FRACTIONS)
    config = replace(config, simulation=SimulationSpec(8.0, 1e-3),
                     gains=replan.replan_gains(config.gains, 1e-3),
                     replan=ReplanSettings(times=times, tau_max=config.planner.tau_max),
                     imperfections=Imperfections(q_noise=1.5e-3, dq_noise=0.015, seed=seed))
    jitter = {}
    for deadbeat in (False, True):
        if deadbeat:
            output, gain = routine.output, replan.SUPERVISOR_OUTPUTS.index("velocity_gain")

            def deadbeat_output(*args, output=output, gain=gain):
                y = output(*args)
                y[gain] = 1.0
                return y

            monkeypatch.setattr(routine, "output", deadbeat_output)
        run = simulate(config, plan)
        jitter[deadbeat] = run.state[run.time >= 6.0, 2:].std(axis=0)
    assert np.all(jitter[False] < jitter[True]), jitter


@pytest.mark.parametrize(("name", "observed"), [("sim1_pp", True), ("sim1_pa", False)])
def test_the_compiled_routine_keeps_the_identifier_and_observer_it_is_built_from(name,
                                                                                observed):
    """The supervisor's per-step routine (ptlum.smc.routine.step) runs the identifier's and
    the observer's compiled kernels itself. Fed the same samples, their public methods
    (MomentumIdentifier.advanced, KalmanObserver.advanced and current_of, with the model
    and friction the supervisor outputs) give the same memory and the same estimate, bit
    for bit: 1.5 s of a 6 % heavier arm driven by two sines on noisy sensors, through the
    observer's scheduled gains, the model's refreshes once identified, and the adapted
    process noise levels; on the Acrobot without an observer, the memory alone (the
    estimate outputs NaN)."""
    from ptlum.plant import NativePlant
    from ptlum.plant.identification import MomentumIdentifier
    from ptlum.plant.observer import KalmanObserver
    from ptlum.smc.replan import ESTIMATE_NAMES

    case = paper_case(name)
    task, dt = case.task, 1e-3
    settings = ReplanSettings(times=(2.9,), observer=observed)
    supervisor = supervisor_system(task, plan_experiment(case.config).p, settings, dt)
    lags = round(settings.max_delay / dt) if observed else 0
    identifier = MomentumIdentifier(task.params, task.q0, friction=settings.friction,
                                    max_relative_error=settings.max_relative_error,
                                    window=settings.identity_window,
                                    passive=(task.system.passive if settings.ratio_from_passive
                                             else None), lags=lags)
    observer = KalmanObserver(dt, max_delay=lags * dt)
    labels = list(SUPERVISOR_OUTPUTS)
    theta_at, identified_at = labels.index("theta_a"), labels.index("identified")
    estimate_at = labels.index(ESTIMATE_NAMES[0])
    arm = NativePlant(task.system, replace(task.params, m2=task.params.m2 * 1.06))
    arm.reset(task.q0)
    rng = np.random.default_rng(3)
    x, memory, estimated = supervisor.initial_state, identifier.initial_state(), \
        observer.initial()
    last_torque, identified = np.zeros(2), []
    for k in range(1500):
        t = k * dt
        measured = arm.state + rng.normal(0.0, [1e-4, 1e-4, 1e-3, 1e-3])
        y = supervisor.output(t, x, np.concatenate([measured, np.zeros(2)]))
        theta, friction = y[theta_at: theta_at + 3], y[theta_at + 3: theta_at + 7]
        model_friction = None if not friction.any() else Friction(*friction)
        if observed:
            expected = observer.current_of(estimated, theta, measured, model_friction)
            assert y[estimate_at: estimate_at + 4].tolist() == expected.tolist(), t
        else:
            assert np.isnan(y[estimate_at: estimate_at + 4]).all()
        torque = np.zeros(2)
        torque[task.system.active] = 0.5 * np.sin(3.0 * t) + 0.2 * np.sin(7.0 * t)
        x = supervisor.dynamics(t, x, np.concatenate([measured, torque]))
        if k > 0:
            memory = identifier.advanced(memory, dt, measured[:2], measured[2:], last_torque)
        estimated = observer.advanced(estimated, theta, measured, torque,
                                      bool(y[identified_at]), model_friction)
        assert x[:identifier.state_size].tolist() == memory.tolist(), t
        last_torque = torque
        identified.append(bool(y[identified_at]))
        arm.step(dt, torque)
    assert any(identified) and not identified[0]   # the model was refreshed on the way


def test_a_push_that_sets_the_elbow_coasting_is_braked():
    """sim1_pp, one elbow pulse of 0.9 N m (sigma 0.07 s) at 2.6 s, after the last scheduled
    re-plan: the elbow gains about 1.5 rad/s, and with the active joint at rest a passive
    joint of the gravity-free arm coasts at constant speed. No recovery lands from that
    speed (the search finds nothing within the margin), so without a brake the elbow
    turns on: measured 15.5 rad off, at 2.7 rad/s at 8 s. With one (ReplanSettings.brake)
    the lost motion is braked, braked again while the push lasts, and a recovery that
    finds nothing from the elbow's remaining drift brakes it once more: at 8 s the arm is
    at rest (3.3e-3 rad/s), 4.9 rad off, where no recovery within the margin lands in the
    2.6 s left (docs/replanning.md, "A brake")."""
    from ptlum.plant.imperfect import Imperfections, Pulse
    from ptlum.smc.replan import replan_gains

    config = paper_case("sim1_pp").config
    plan = plan_experiment(config)
    config = replace(config, simulation=SimulationSpec(8.0, 1e-3),
                     gains=replan_gains(config.gains, 1e-3),
                     imperfections=Imperfections(pulses=(Pulse(2, 2.6, 0.07, 0.9),)))
    settings = ReplanSettings(times=(0.5, 1.0, 1.5, 2.0), tau_max=3.0, settle_by=8.0)
    target = np.array(plan.qd)
    braked = simulate(replace(config, replan=settings), plan)
    assert any("braked to rest" in e["reason"] for e in braked.replans)
    assert np.abs(braked.state[-1, 2:]).max() < 1e-2
    coasting = simulate(replace(config, replan=replace(settings, brake=False)), plan)
    assert not any("braked" in e["reason"] for e in coasting.replans)
    assert abs(coasting.state[-1, 3]) > 1.0
    off = [np.abs(run.state[-1, :2] - target).max() for run in (braked, coasting)]
    assert off[0] < 0.5 * off[1]
