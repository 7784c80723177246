"""``ptlum paper``: reproduce the paper's six cases and check its claims."""

from __future__ import annotations

import argparse
from pathlib import Path

from ptlum.atomic import check_replaceable, check_writable_folder
from ptlum.fmu import FMI_VERSIONS, IMPLEMENTATIONS

from ..paper import (
    CaseVerdict,
    default_paper_folder,
    format_table,
    paper_folder_entries,
    reproduce_paper,
)
from .arguments import reporting

__all__ = ["configure_parser", "main"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``ptlum paper``."""
    parser.add_argument("--plant", choices=IMPLEMENTATIONS, default="fmu-cs",
                        help="plant implementation for every case (default fmu-cs)")
    parser.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, default=2,
                        help="the FMI version of ptlum's FMU for fmu-cs / fmu-me (default 2)")
    parser.add_argument("--out", default=None, help="output folder (default runs/paper)")


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum paper``; exit 0 only if every claim holds."""

    def report(verdict: CaseVerdict) -> None:
        print(f"{verdict.case}: {'claims hold' if verdict.holds else 'CLAIM FAILED'} "
              f"(h = {verdict.plan_h:.1e}, peak |tau_a| = {verdict.peak_tau_a:.3f} N m, "
              f"terminal error {verdict.terminal_error:.2e})", flush=True)

    folder = Path(args.out) if args.out else default_paper_folder()
    check_writable_folder(folder, "--out")
    check_replaceable(folder, paper_folder_entries(), "--out")
    verdicts = reproduce_paper(args.plant, folder, report=report,
                               fmi_version=args.fmi_version)
    held = sum(v.holds for v in verdicts)
    with reporting():
        print()
        print(format_table(verdicts))
        print(f"\n{held} of {len(verdicts)} cases hold every claim; table in "
              f"{folder / 'paper.md'}")
    return 0 if held == len(verdicts) else 1
