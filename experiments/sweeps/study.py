"""The README's robustness study: sim1_pp's success rate against relative mass error.

"Relative mass error x" means: the true link masses m1 and m2 are each drawn
uniformly and independently within +-x of the model's (``"plant.m1"`` and
``"plant.m2"`` = ``{ relative = x }``); lengths and inertias are as modelled, and the
planner and the controller keep the nominal model. A sample succeeds when its
terminal error (h at tf) is at most 1e-2. Every level uses the same seed, so sample i
draws the same unit numbers at every level (common random numbers: the levels differ
only in the size of the error).

Run it with::

    python benchmarks/study_mass_error.py --workers 2          # 5 levels x 200 samples, fmu-cs

Each level is an ordinary sweep folder under ``--out`` (default
``runs/sweeps/study_sim1_pp_mass/``, with its report figures), resumed if it exists;
``study.md`` (the table), ``study.csv`` and ``study.png`` go beside them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ptlum.atomic import atomic_path, write_text_atomic

from ..reports.sweep_report import sweep_statistics, write_report
from .config import DEFAULT_THRESHOLD, SweepConfig, sweep_from_dict
from .runner import run_sweep, sweep_client

__all__ = ["mass_error_sweep", "mass_error_study", "format_study", "LEVELS"]

LEVELS = (0.0, 0.05, 0.10, 0.15, 0.20)


def mass_error_sweep(level: float, samples: int = 200, seed: int = 0,
                     implementation: str = "fmu-cs", threshold: float = DEFAULT_THRESHOLD,
                     base: str | Path | None = None) -> SweepConfig:
    """The sweep of one level: m1 and m2 each uniform within +-``level`` of nominal.

    Parameters
    ----------
    level : float
        Relative mass error, e.g. 0.10 for +-10 %.
    samples, seed : int
    implementation : str, default "fmu-cs"
    threshold : float, default 1e-2
    base : path-like, optional
        The base config; default the paper's sim1_pp.

    Returns
    -------
    SweepConfig

    Examples
    --------
    >>> sweep = mass_error_sweep(0.05, samples=10)
    >>> sweep.name, sweep.columns
    ('sim1_pp_mass_05pct', ('plant.m1', 'plant.m2'))
    """
    from ..paper import paper_config

    return sweep_from_dict({
        "name": f"sim1_pp_mass_{round(100 * level):02d}pct",
        "base": str(base if base is not None else paper_config("sim1_pp")),
        "samples": samples, "seed": seed, "implementation": implementation,
        "success_threshold": threshold,
        "vary": {"plant.m1": {"relative": level}, "plant.m2": {"relative": level}}})


def mass_error_study(levels: Sequence[float] = LEVELS, samples: int = 200, seed: int = 0,
                     implementation: str = "fmu-cs", workers: int | None = None,
                     out: str | Path = "runs/sweeps/study_sim1_pp_mass",
                     threshold: float = DEFAULT_THRESHOLD, progress: bool = False) -> list[dict]:
    """Run the study on one local cluster and write its table and figure.

    Parameters
    ----------
    levels : sequence of float
        Relative mass errors (fractions).
    samples : int, default 200
        Samples per level.
    seed : int, default 0
    implementation : str, default "fmu-cs"
    workers : int, optional
        Local worker processes (default the core count).
    out : path-like
        Study folder; one sweep folder per level inside, resumed when present.
    threshold : float, default 1e-2
    progress : bool, default False

    Returns
    -------
    list of dict
        Per level: ``level``, ``samples``, ``successes``, ``success_rate``, ``failed``,
        ``median``, ``p95`` and ``max`` terminal error.

    Examples
    --------
    It starts a Dask cluster, so this one is not run as a doctest::

        table = mass_error_study(levels=(0.0, 0.1), samples=4, workers=1, out="/tmp/study")
        [row["level"] for row in table]             # [0.0, 0.1]
    """
    out = Path(out)
    sweeps = [mass_error_sweep(level, samples, seed, implementation, threshold)
              for level in levels]
    table = []
    with sweep_client(workers=workers) as client:
        for level, sweep in zip(levels, sweeps, strict=True):
            outcome = run_sweep(sweep, out / sweep.name, client=client, resume=True,
                                progress=progress)
            write_report(sweep, outcome.rows, outcome.folder)
            stats = sweep_statistics(outcome.rows)
            quantiles = stats["quantiles"]
            table.append({"level": level, "samples": stats["samples"],
                          "successes": stats["successes"],
                          "success_rate": stats["success_rate"], "failed": stats["failed"],
                          "median": quantiles.get(0.5), "p95": quantiles.get(0.95),
                          "max": stats["max"]})
    write_text_atomic(out / "study.md", format_study(table, threshold, implementation))
    header = list(table[0])
    write_text_atomic(out / "study.csv", ",".join(header) + "\n" + "".join(
        ",".join(repr(row[key]) for key in header) + "\n" for row in table))
    _plot(out / "study.png", table, threshold)
    return table


def format_study(table: Sequence[dict], threshold: float = 1e-2,
                 implementation: str = "fmu-cs") -> str:
    """The study as a Markdown table.

    Examples
    --------
    >>> print(format_study([{"level": 0.1, "samples": 200, "successes": 150,
    ...                      "success_rate": 0.75, "failed": 0, "median": 4e-3,
    ...                      "p95": 2e-2, "max": 3e-2}]).splitlines()[2])
    | +-10 % | 200 | 75.0 % (150/200) | 4.0e-03 | 2.0e-02 | 3.0e-02 |
    """
    lines = [f"| mass error (m1, m2 each) | samples | success (h <= {threshold:g}) "
             f"| median h | 95 % h | max h |",
             "|---|---|---|---|---|---|"]
    for row in table:
        lines.append(f"| +-{100 * row['level']:g} % | {row['samples']} | "
                     f"{100 * row['success_rate']:.1f} % ({row['successes']}/"
                     f"{row['samples']}) | {row['median']:.1e} | {row['p95']:.1e} | "
                     f"{row['max']:.1e} |")
    return "\n".join(lines) + "\n"


def _plot(path: Path, table: Sequence[dict], threshold: float) -> Path:
    figure = Figure(figsize=(5.0, 3.4), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    axes.plot([100 * row["level"] for row in table], [row["success_rate"] for row in table],
              marker="o")
    axes.set_xlabel("relative mass error of m1 and m2 (+- %)")
    axes.set_ylabel(f"success rate (h <= {threshold:g})")
    axes.set_ylim(-0.05, 1.05)
    axes.grid(alpha=0.3)
    axes.set_title("sim1_pp: success against model error")
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", dpi=110)
    return path
