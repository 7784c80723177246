"""``ptlum paper``: the claims table and its exit status."""

import json
from dataclasses import replace

import pytest

from ptlum.experiments import cli, paper
from ptlum.planner.optimize import DEFAULT_TOLERANCE


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    folder = tmp_path_factory.mktemp("paper")
    return folder, paper.reproduce_paper("fmu-cs", folder, cases=("sim1_pp", "sim3_pa"))


def test_reproduction_holds_the_claims_and_writes_the_tables(reproduced):
    folder, verdicts = reproduced
    assert [v.case for v in verdicts] == ["sim1_pp", "sim3_pa"]
    for verdict in verdicts:
        assert verdict.holds and verdict.plant == "fmu-cs"
        assert verdict.peak_tau_a < verdict.tau_bound and verdict.plan_h <= DEFAULT_TOLERANCE
        assert (folder / verdict.case / "summary.json").exists()
    table = (folder / "paper.md").read_text()
    assert table.count("\n| sim") == 2 and "**NO**" not in table
    assert [row["case"] for row in json.loads((folder / "paper.json").read_text())] == [
        "sim1_pp", "sim3_pa"]


def test_a_broken_claim_is_marked_and_fails(reproduced):
    _, verdicts = reproduced
    over_bound = replace(verdicts[0], peak_tau_a=verdicts[0].tau_bound + 0.1)
    missed = replace(verdicts[1], reached=False)
    assert not over_bound.holds and not missed.holds
    table = paper.format_table([over_bound, missed])
    assert "**EXCEEDED**" in table and "**NO**" in table


def test_command_exits_0_when_every_claim_holds(tmp_path, capsys):
    assert cli.main(["paper", "--plant", "native", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "6 of 6 cases hold every claim" in out
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_dir()) == sorted(paper.case_names())


def test_command_exits_1_when_a_claim_fails(tmp_path, monkeypatch, capsys):
    real_check = paper.check_case

    def strict(outcome):  # a bound no run can meet: the command must say so and exit 1
        return replace(real_check(outcome), tau_bound=0.0)

    monkeypatch.setattr(paper.reproduce, "check_case", strict)
    assert cli.main(["paper", "--plant", "fmu-cs", "--out", str(tmp_path)]) == 1
    assert "0 of 6 cases hold every claim" in capsys.readouterr().out


def test_an_interrupted_reproduction_leaves_the_previous_folder_whole(reproduced, monkeypatch):
    folder, _ = reproduced
    before = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))
    real_run = paper.reproduce.run_experiment
    calls = []

    def interrupted_at_the_second_case(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_run(*args, **kwargs)

    monkeypatch.setattr(paper.reproduce, "run_experiment", interrupted_at_the_second_case)
    with pytest.raises(KeyboardInterrupt):
        paper.reproduce_paper("native", folder, cases=("sim3_pa", "sim1_pp"))
    assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")) == before
    # ... and no temporary folder is left beside it.
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.")]
