"""The paper's six cases: its configs ``experiments/paper/<case>.toml``, the one place
they are written (``docs/cases.md`` explains the values and their errata)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from ptlum.errors import UsageError
from ptlum.planner import Task
from ptlum.plant import PlantParams, System
from ptlum.smc import SMCGains

from ..config import ExperimentConfig, load_config

__all__ = ["PaperCase", "paper_config", "paper_case", "paper_cases", "case_names"]

_FOLDER = Path(__file__).resolve().parent


@dataclass(frozen=True)
class PaperCase:
    """One case of the paper, read from its config.

    Attributes
    ----------
    config : ExperimentConfig
        The case's config, ``[paper]`` section included.
    """

    config: ExperimentConfig

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def system(self) -> System:
        return self.config.system

    @property
    def params(self) -> PlantParams:
        return self.config.params

    @property
    def task(self) -> Task:
        """The task with the printed target (an Acrobot's may lie just off its curve)."""
        return self.config.task

    @property
    def q0(self) -> tuple[float, float]:
        return self.config.q0

    @property
    def qd(self) -> tuple[float, float]:
        return self.config.qd

    @property
    def tf(self) -> float:
        return self.config.tf

    @property
    def gains(self) -> SMCGains:
        return self.config.gains

    @property
    def tau_bound(self) -> float:
        """The paper's bound on the peak active torque (N m)."""
        return self.config.paper.tau_bound

    @property
    def table3(self) -> tuple[float, ...]:
        """The paper's Table 3 vector [rho1..3, b11, b21, b22, b31, b32, b33]."""
        return self.config.paper.table3


def paper_config(case: str) -> Path:
    """Path of the shipped config of one of the six cases.

    Examples
    --------
    >>> paper_config("sim1_pp").name
    'sim1_pp.toml'
    """
    path = _FOLDER / f"{case}.toml"
    if not path.is_file():
        raise UsageError(f"unknown paper case {case!r}; expected one of "
                         f"{', '.join(case_names())}")
    return path


@functools.cache
def paper_case(case: str) -> PaperCase:
    """One of the six cases, loaded from its config (once per process).

    Examples
    --------
    >>> case = paper_case("sim2_pp")
    >>> case.params.J2, case.tau_bound        # J2 corrected: erratum E3
    (0.1875, 15.0)
    """
    config = load_config(paper_config(case))
    if config.paper is None:
        raise UsageError(f"{paper_config(case)} has no [paper] section")
    return PaperCase(config)


@functools.cache
def case_names() -> tuple[str, ...]:
    """The cases in the paper's order: Simulation I to III, Pendubot before Acrobot.

    Examples
    --------
    >>> case_names()
    ('sim1_pp', 'sim1_pa', 'sim2_pp', 'sim2_pa', 'sim3_pp', 'sim3_pa')
    """
    cases = [paper_case(path.stem) for path in _FOLDER.glob("*.toml")]
    cases.sort(key=lambda c: (c.config.paper.simulation, c.system is not System.PENDUBOT))
    return tuple(case.name for case in cases)


def paper_cases() -> dict[str, PaperCase]:
    """All six cases by name, in the paper's order."""
    return {name: paper_case(name) for name in case_names()}
