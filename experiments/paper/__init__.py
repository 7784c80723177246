"""The paper's six cases (their configs are the ``*.toml`` files of this folder) and
their reproduction against the paper's claims (``ptlum paper``)."""

from .cases import PaperCase, case_names, paper_case, paper_cases, paper_config
from .reproduce import (
    PAPER_H_MIN,
    REACH_ANGLE,
    REACH_SPEED,
    CaseVerdict,
    check_case,
    default_paper_folder,
    format_table,
    paper_folder_entries,
    reproduce_paper,
)

__all__ = ["PaperCase", "case_names", "paper_case", "paper_cases", "paper_config",
           "PAPER_H_MIN", "REACH_ANGLE", "REACH_SPEED", "CaseVerdict", "check_case",
           "default_paper_folder", "paper_folder_entries", "format_table", "reproduce_paper"]
