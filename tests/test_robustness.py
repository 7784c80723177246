"""The robustness benchmark: every category produces its runs and rates, on the quick grid."""

import csv
import json

from ptlum.experiments import cli
from ptlum.experiments.paper import paper_config
from ptlum.experiments.robustness import CATEGORIES, robustness_runs


def test_the_grid_has_every_category_on_its_levels():
    full, quick = robustness_runs(3.0), robustness_runs(3.0, quick=True)
    count = {c: sum(r.category == c for r in full) for c in CATEGORIES}
    assert count == {"model": 10 * 21, "measurement_noise": 210, "torque_noise": 210,
                     "torque_response": 21, "delay": 21, "perturbations": 50}
    assert len(quick) == 51
    # Friction and the Coulomb level scale with the case's torque bound.
    assert max(r.level for r in full if r.parameter == "cf1") == 0.02 * 3.0
    assert max(r.level for r in full if r.category == "delay") == 0.02


def test_quick_benchmark_writes_its_rates_and_runs(tmp_path, capsys):
    out = tmp_path / "robustness"
    assert cli.main(["robustness", str(paper_config("sim3_pa")), "--quick", "--workers", "1",
                     "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "robustness.json").read_text())
    assert set(summary["categories"]) == set(CATEGORIES) and summary["runs"] == 51
    assert all(0.0 <= v <= 1.0 for v in summary["categories"].values())
    assert abs(summary["score"] - sum(summary["categories"].values()) / 6) < 1e-12
    with open(out / "runs.csv") as table:
        rows = list(csv.DictReader(table))
    assert len(rows) == 51
    # Open loop: no supervisor, so no share of a hold's slope and no stop (unknown in a
    # run that diverged: k = 2 here).
    assert all(r["hold_scale"] == "nan" for r in rows)
    assert all(r["stops"] == ("nan" if r["error"] else "0") for r in rows)
    # The unperturbed levels (the nominal arm, no noise, an ideal actuator, no delay) are
    # the paper's case itself, which the open loop reaches.
    nominal = [r for r in rows if (r["category"] == "model" and r["parameter"] in
                                   ("m1", "m2", "L1", "L2", "J1", "J2") and
                                   float(r["level"]) == 1.0)
               or (r["category"] in ("measurement_noise", "torque_noise", "delay")
                   and float(r["level"]) == 0.0)]
    assert len(nominal) == 6 + 2 + 2 + 1 and all(r["success"] == "True" for r in nominal)
    assert (out / "robustness.png").stat().st_size > 10_000
    assert "| **total** |" in (out / "robustness.md").read_text()
    assert "| **total** |" in capsys.readouterr().out


def test_a_config_without_a_torque_bound_is_refused(tmp_path, capsys):
    text = paper_config("sim3_pa").read_text()
    config = tmp_path / "c.toml"
    config.write_text("\n".join(line for line in text.splitlines()
                                if not line.startswith("tau_max")) + "\n")
    assert cli.main(["robustness", str(config), "--quick", "--out",
                     str(tmp_path / "out")]) == 2
    assert "planner.tau_max" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
