"""``ptlum config``: the config files' JSON Schema, a starter config, a check."""

from __future__ import annotations

import argparse
import json

from ..config import SCHEMA_KINDS, config_template, json_schema, load_config
from ..sweeps.config import load_sweep

__all__ = ["configure_parser", "main"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """The ``config`` subcommands.

    Examples
    --------
    >>> import argparse
    >>> parser = argparse.ArgumentParser()
    >>> configure_parser(parser)
    >>> parser.parse_args(["template", "--system", "acrobot"]).system
    'acrobot'
    """
    actions = parser.add_subparsers(dest="config_command", required=True, metavar="ACTION")
    schema = actions.add_parser(
        "schema", help="print the JSON Schema of a config kind (for editors)",
        description="Print the JSON Schema of experiment or sweep configs. Save it and point "
                    "your editor's TOML support at it, e.g. a first line "
                    "'#:schema ./experiment.schema.json' for Taplo / Even Better TOML.")
    schema.add_argument("--kind", choices=tuple(SCHEMA_KINDS), default="experiment",
                        help="which config kind (default experiment)")
    template = actions.add_parser("template", help="print a commented starter config")
    template.add_argument("--system", choices=("pendubot", "acrobot"), default="pendubot",
                          help="which arm (default pendubot)")
    check = actions.add_parser("check", help="validate a config file and say so")
    check.add_argument("file", help="an experiment or sweep config (TOML)")
    check.add_argument("--kind", choices=tuple(SCHEMA_KINDS), default="experiment")


def main(args: argparse.Namespace) -> int:
    """Run ``ptlum config ACTION``; bad input raises UsageError (exit 2)."""
    if args.config_command == "schema":
        print(json.dumps(json_schema(args.kind), indent=2))
    elif args.config_command == "template":
        print(config_template(args.system), end="")
    else:
        loaded = load_config(args.file) if args.kind == "experiment" else load_sweep(args.file)
        print(f"{args.file}: a valid {args.kind} config ({loaded.name})")
    return 0
