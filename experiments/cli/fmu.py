"""``ptlum fmu``: build the plant FMU.

``ptlum fmu build [--out PATH] [--force]`` compiles ``fmu/src`` against fmpy's FMI 2.0
headers and writes the FMU (default ``build/PlanarTwoLink.fmu``), unless an FMU built
from the same sources and compiler is already there.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ptlum.fmu import DEFAULT_FMU_PATH, build_fmu, fmu_is_current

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
                    "the FMI 2.0 headers shipped with fmpy, and zip the FMU.")
    build.add_argument("--out", type=Path, default=DEFAULT_FMU_PATH, metavar="PATH",
                       help=f"where to write the FMU (default: {DEFAULT_FMU_PATH})")
    build.add_argument("--force", action="store_true",
                       help="rebuild even when the FMU is up to date")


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
    >>> main(argparse.Namespace(fmu_command="build", out=out, force=False))  # doctest: +ELLIPSIS
    built .../PlanarTwoLink.fmu
    0
    """
    if args.fmu_command == "build":
        was_current = not args.force and fmu_is_current(args.out)
        path = build_fmu(args.out, force=args.force)
        print(f"{'up to date' if was_current else 'built'} {path}")
    return 0
