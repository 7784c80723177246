"""The paper reproduced: plan and run its six cases and hold each against its claims.

For every case the table puts the paper's claim beside ptlum's result:

- reached: at t = tf = 3 s both joints within 2e-3 rad of the target and
  below 1e-2 rad/s (the settling time to 1e-3 rad is reported beside it);
- peak |tau_a| below the paper's bound (3, 10, 15, 40, 25, 3 N m);
- the planner's h below the paper's h_min = 5e-4 (ptlum plans to <= 1e-6);
- peak |dq| and the simulated terminal error, reported (the paper's velocity
  figures are read off plots and are loose, ``docs/cases.md``, so they are not
  held as claims).

:func:`reproduce_paper` writes the table as Markdown (``paper.md``) and JSON
(``paper.json``) beside the six run folders, all assembled as one folder that
appears only when every case has run (``ptlum paper`` exits 0 only if every
claim holds).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from ptlum.atomic import assembled_folder, write_text_atomic
from ptlum.planner.optimize import DEFAULT_SETTINGS

from ..run import RunOutcome, run_experiment
from .cases import case_names, paper_case

__all__ = ["REACH_ANGLE", "REACH_SPEED", "PAPER_H_MIN", "CaseVerdict", "check_case",
           "reproduce_paper", "format_table", "default_paper_folder", "paper_folder_entries"]

#: The paper's PSO stopping threshold on h: the ``pso`` method's default ``h_min``.
PAPER_H_MIN = DEFAULT_SETTINGS["pso"]["h_min"]
#: "Reached at tf": |q - qd| within this on both joints (rad) ...
REACH_ANGLE = 2e-3
#: ... and |dq| below this (rad/s).
REACH_SPEED = 1e-2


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


def default_paper_folder() -> Path:
    """``runs/paper`` in the current folder."""
    return Path("runs") / "paper"


def paper_folder_entries() -> set[str]:
    """What a paper folder holds: a run folder per case and the two tables."""
    return set(case_names()) | {"paper.md", "paper.json"}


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
        tau_bound=config.paper.tau_bound, peak_dq=summary["peak_abs_dq"],
        terminal_error=summary["terminal_error"], plan_h=outcome.plan.fitness,
        plan_wall_s=outcome.plan.wall_s)


def reproduce_paper(implementation: str = "fmu-cs", folder=None,
                    cases: Sequence[str] | None = None,
                    report: Callable[[CaseVerdict], None] | None = None,
                    fmi_version: int = 2) -> list[CaseVerdict]:
    """Plan and run each case, writing ``<folder>/<case>/`` and the tables.

    Parameters
    ----------
    implementation : str, default "fmu-cs"
        Plant implementation for every case.
    folder : path-like, optional
        Output folder, default ``runs/paper``; it appears (replacing an older one)
        only when every case has run.
    cases : sequence of str, optional
        Which cases to run (default all six, :func:`case_names`).
    report : callable, optional
        ``report(verdict)`` after each case (progress on long work).
    fmi_version : {2, 3}, default 2
        Which build of ptlum's FMU the fmu-cs / fmu-me plants run.

    Returns
    -------
    list of CaseVerdict
    """
    cases = case_names() if cases is None else tuple(cases)
    target = Path(folder) if folder is not None else default_paper_folder()
    verdicts = []
    with assembled_folder(target, paper_folder_entries(), "paper folder") as tmp:
        for case in cases:
            config = replace(paper_case(case).config, fmi_version=fmi_version)
            outcome = run_experiment(config, implementation, folder=tmp / case,
                                     continuous=False)
            verdict = check_case(outcome)
            verdicts.append(verdict)
            if report is not None:
                report(verdict)
        write_text_atomic(tmp / "paper.md", format_table(verdicts) + "\n")
        write_text_atomic(tmp / "paper.json", json.dumps(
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
