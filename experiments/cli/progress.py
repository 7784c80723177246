"""The planner's progress bar on a terminal (tqdm)."""

from __future__ import annotations

import sys

__all__ = ["ProgressBar", "planner_progress"]


class ProgressBar:
    """A tqdm bar fed by the planner's callback (iteration, best score, evaluations)."""

    def __init__(self, label: str):
        from tqdm import tqdm

        self._bar = tqdm(desc=f"plan {label}", unit="it", file=sys.stderr, leave=False,
                         dynamic_ncols=True)

    def __call__(self, iteration: int, best: float, evaluations: int) -> None:
        self._bar.update(iteration - self._bar.n)
        self._bar.set_postfix_str(f"best {best:.3e}, {evaluations} evals", refresh=False)

    def close(self) -> None:
        self._bar.close()


def planner_progress(label: str, quiet: bool) -> ProgressBar | None:
    """A bar on a terminal unless ``quiet``; None for a pipe or a log file."""
    return ProgressBar(label) if not quiet and sys.stderr.isatty() else None
