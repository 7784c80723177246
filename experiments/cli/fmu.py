"""``ptlum fmu``: build the plant FMU, or inspect any FMU.

``ptlum fmu build [--fmi-version 2|3] [--out PATH] [--force]`` compiles ``fmu/src``
against fmpy's FMI headers and writes the FMU (default ``build/PlanarTwoLink.fmu``, or
``build/PlanarTwoLink-fmi3.fmu`` for FMI 3.0), unless an FMU built from the same sources
and compiler is already there. ``ptlum fmu inspect FMU`` prints an
FMU's variables and a suggested ``[plant.variables]`` table
(:func:`ptlum.fmu.mapping.inspect_fmu`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ptlum.fmu import (
    DEFAULT_FMU3_PATH,
    DEFAULT_FMU_PATH,
    FMI_VERSIONS,
    build_fmu,
    fmu_is_current,
)

__all__ = ["configure_parser", "main"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Add the ``fmu`` subcommands to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The parser of ``ptlum fmu``.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser(prog="ptlum fmu")
    >>> configure_parser(parser)
    >>> parser.parse_args(["build", "--force"]).force
    True
    """
    actions = parser.add_subparsers(dest="fmu_command", required=True, metavar="ACTION")
    build = actions.add_parser(
        "build", help="compile and zip the plant FMU (only when a source changed)",
        description="Compile fmu/src with the C compiler ($CC, cc, gcc or clang) against "
                    "the FMI headers shipped with fmpy, and zip the FMU.")
    build.add_argument("--fmi-version", type=int, choices=FMI_VERSIONS, default=2,
                       help="FMI 2.0 or 3.0 (default 2)")
    build.add_argument("--out", type=Path, default=None, metavar="PATH",
                       help=f"where to write the FMU (default: {DEFAULT_FMU_PATH}, or "
                            f"{DEFAULT_FMU3_PATH} for FMI 3.0)")
    build.add_argument("--force", action="store_true",
                       help="rebuild even when the FMU is up to date")
    inspect = actions.add_parser(
        "inspect", help="list an FMU's variables and suggest a [plant.variables] table",
        description="Print the variables of any FMU (name, causality, variability, type, "
                    "unit, start) and a suggested mapping onto ptlum's signals.")
    inspect.add_argument("fmu", type=Path, metavar="FMU", help="the FMU file")


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum fmu ACTION``; return the exit status.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by :func:`configure_parser`.

    Returns
    -------
    int
        0 on success; failures raise UsageError (exit 2).

    Examples
    --------
    >>> import argparse, tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "PlanarTwoLink.fmu"
    >>> main(argparse.Namespace(fmu_command="build", out=out, force=False, fmi_version=2))
    ... # doctest: +ELLIPSIS
    built .../PlanarTwoLink.fmu
    0
    """
    if args.fmu_command == "inspect":
        from ptlum.fmu.mapping import inspect_fmu

        print(inspect_fmu(args.fmu))
    elif args.fmu_command == "build":
        version = getattr(args, "fmi_version", 2)
        out = args.out or (DEFAULT_FMU3_PATH if version == 3 else DEFAULT_FMU_PATH)
        was_current = not args.force and fmu_is_current(out, fmi_version=version)
        path = build_fmu(out, force=args.force, fmi_version=version)
        print(f"{'up to date' if was_current else 'built'} {path}")
    return 0
