"""The README's robustness study: sim1_pp's success rate against relative mass error.

A thin command over :func:`ptlum.experiments.sweeps.study.mass_error_study` (see its
docstring for what is drawn and how success is judged)::

    .venv/bin/python benchmarks/study_mass_error.py --workers 2   # 5 levels x 200, fmu-cs

Each level is an ordinary sweep folder under ``--out`` (resumed if it exists);
``study.md``, ``study.csv`` and ``study.png`` go beside them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ptlum.experiments.sweeps.study import LEVELS, format_study, mass_error_study


def main(argv: Sequence[str] | None = None) -> int:
    """Run the study and print its table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--levels", type=float, nargs="+", default=list(LEVELS),
                        help="relative mass errors (fractions)")
    parser.add_argument("--plant", default="fmu-cs")
    parser.add_argument("--out", default="runs/sweeps/study_sim1_pp_mass")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    table = mass_error_study(args.levels, args.samples, implementation=args.plant,
                             workers=args.workers, out=args.out,
                             progress=not args.quiet and sys.stderr.isatty())
    print(format_study(table, implementation=args.plant), end="")
    print(f"-> {args.out}/study.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
