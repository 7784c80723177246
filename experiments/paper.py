"""``ptlum paper``: plan and run the paper's six cases and check its claims.

For every case the table puts the paper's claim beside ptlum's result:

- reached: at t = tf = 3 s both joints within 2e-3 rad of the target and
  below 1e-2 rad/s (the settling time to 1e-3 rad is reported beside it);
- peak |tau_a| below the paper's bound (3, 10, 15, 40, 25, 3 N m);
- the planner's h below the paper's h_min = 5e-4 (ptlum plans to <= 1e-6);
- peak |dq| and the simulated terminal error, reported (the paper's velocity
  figures are read off plots and are loose, NOTES section 6, so they are not
  held as claims).

The command exits 0 only if every claim holds, and writes the table as
Markdown (``paper.md``) and JSON (``paper.json``) beside the six run folders.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ptlum.atomic import check_writable_folder, write_text_atomic
from ptlum.fmu import IMPLEMENTATIONS
from ptlum.plant import PAPER_H_MIN, presets

from .config import load_config
from .run import RunOutcome, run_experiment

__all__ = ["CASES", "REACH_ANGLE", "REACH_SPEED", "PLAN_H", "CaseVerdict", "paper_config",
           "check_case", "reproduce_paper", "format_table", "configure_parser", "main"]

CASES = ("sim1_pp", "sim1_pa", "sim2_pp", "sim2_pa", "sim3_pp", "sim3_pa")
#: "Reached at tf": |q - qd| within this on both joints (rad) ...
REACH_ANGLE = 2e-3
#: ... and |dq| below this (rad/s).
REACH_SPEED = 1e-2
#: ptlum's own planning target for h, far below the paper's h_min.
PLAN_H = 1e-6


@dataclass
class CaseVerdict:
    """One row of the table: a case's claims and ptlum's measurements."""

    case: str
    plant: str
    reached: bool
    settling_time: float | None
    peak_tau_a: float
    tau_bound: float
    peak_dq: list
    terminal_error: float
    plan_h: float
    plan_wall_s: float

    @property
    def torque_ok(self) -> bool:
        return self.peak_tau_a <= self.tau_bound

    @property
    def plan_ok(self) -> bool:
        return self.plan_h <= PAPER_H_MIN

    @property
    def holds(self) -> bool:
        """Every claim of the paper for this case holds."""
        return self.reached and self.torque_ok and self.plan_ok


def paper_config(case: str) -> Path:
    """Path of the shipped config of one of the six cases."""
    return Path(str(resources.files("ptlum.experiments") / "paper" / f"{case}.toml"))


def check_case(outcome: RunOutcome) -> CaseVerdict:
    """Hold one run against the paper's claims for its case.

    Parameters
    ----------
    outcome : RunOutcome

    Returns
    -------
    CaseVerdict
    """
    summary, config = outcome.summary, outcome.config
    at_tf = summary["at_tf"]
    q = [at_tf["q1"], at_tf["q2"]]
    dq = [at_tf["dq1"], at_tf["dq2"]]
    reached = (all(abs(a - b) <= REACH_ANGLE for a, b in zip(q, summary["target"], strict=True))
               and all(abs(v) <= REACH_SPEED for v in dq))
    return CaseVerdict(
        case=config.name, plant=summary["plant"], reached=reached,
        settling_time=summary["settling_time"],
        peak_tau_a=summary["peak_abs_tau"][config.system.active],
        tau_bound=presets[config.name].tau_bound, peak_dq=summary["peak_abs_dq"],
        terminal_error=summary["terminal_error"], plan_h=outcome.plan.fitness,
        plan_wall_s=outcome.plan.wall_s)


def reproduce_paper(implementation: str = "fmu-cs", folder=None, cases=CASES,
                    report=None) -> list[CaseVerdict]:
    """Plan and run each case, writing ``<folder>/<case>/`` and the tables.

    Parameters
    ----------
    implementation : str, default "fmu-cs"
        Plant implementation for every case.
    folder : path-like, optional
        Output folder, default ``runs/paper``.
    cases : sequence of str
        Which of the six cases to run.
    report : callable, optional
        ``report(verdict)`` after each case (progress on long work).

    Returns
    -------
    list of CaseVerdict
    """
    folder = Path(folder) if folder is not None else Path("runs") / "paper"
    verdicts = []
    for case in cases:
        outcome = run_experiment(load_config(paper_config(case)), implementation,
                                 folder=folder / case, continuous=False)
        verdict = check_case(outcome)
        verdicts.append(verdict)
        if report is not None:
            report(verdict)
    write_text_atomic(folder / "paper.md", format_table(verdicts) + "\n")
    write_text_atomic(folder / "paper.json", json.dumps(
        [dict(vars(v), holds=v.holds) for v in verdicts], indent=2) + "\n")
    return verdicts


def _yes(flag: bool) -> str:
    return "yes" if flag else "**NO**"


def format_table(verdicts: list[CaseVerdict]) -> str:
    """The claims table as Markdown.

    Parameters
    ----------
    verdicts : list of CaseVerdict

    Returns
    -------
    str
    """
    lines = [
        "| case | plant | reached by 3 s (paper: yes) | settling time (s) "
        "| peak abs tau_a (N m) | paper's bound | peak abs dq (rad/s) | terminal error "
        "| planner h | paper's h_min | claims hold |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for v in verdicts:
        settled = f"{v.settling_time:.3f}" if v.settling_time is not None else "never"
        lines.append(
            f"| {v.case} | {v.plant} | {_yes(v.reached)} | {settled} | {v.peak_tau_a:.3f} "
            f"| < {v.tau_bound:g} {'ok' if v.torque_ok else '**EXCEEDED**'} "
            f"| {v.peak_dq[0]:.2f}, {v.peak_dq[1]:.2f} | {v.terminal_error:.2e} "
            f"| {v.plan_h:.1e} | {PAPER_H_MIN:g} {'ok' if v.plan_ok else '**MISSED**'} "
            f"| {_yes(v.holds)} |")
    return "\n".join(lines)


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ptlum paper``."""
    parser.add_argument("--plant", choices=IMPLEMENTATIONS, default="fmu-cs",
                        help="plant implementation for every case (default fmu-cs)")
    parser.add_argument("--out", default=None, help="output folder (default runs/paper)")


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum paper``; exit 0 only if every claim holds."""

    def report(verdict: CaseVerdict) -> None:
        print(f"{verdict.case}: {'claims hold' if verdict.holds else 'CLAIM FAILED'} "
              f"(h = {verdict.plan_h:.1e}, peak |tau_a| = {verdict.peak_tau_a:.3f} N m, "
              f"terminal error {verdict.terminal_error:.2e})", flush=True)

    folder = check_writable_folder(Path(args.out) if args.out else Path("runs") / "paper",
                                   "--out")
    verdicts = reproduce_paper(args.plant, folder, report=report)
    print()
    print(format_table(verdicts))
    held = sum(v.holds for v in verdicts)
    print(f"\n{held} of {len(verdicts)} cases hold every claim; table in {folder / 'paper.md'}")
    return 0 if held == len(verdicts) else 1
