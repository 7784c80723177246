"""Config files: their declared schema, validation with one-line messages, the
experiment config as domain objects, and the starter template.

:mod:`~ptlum.experiments.config.schema` declares both kinds (experiment, sweep);
:mod:`~ptlum.experiments.config.validation` checks a parsed file against one;
:mod:`~ptlum.experiments.config.experiment` builds :class:`ExperimentConfig`;
:mod:`~ptlum.experiments.config.template` prints a starter file and the JSON Schema.
"""

from .experiment import (
    ExperimentConfig,
    PlannerSpec,
    SimulationSpec,
    config_from_dict,
    config_from_text,
    load_config,
    read_toml,
)
from .template import SCHEMA_KINDS, config_template, json_schema
from .validation import convert

__all__ = ["ExperimentConfig", "PlannerSpec", "SimulationSpec", "config_from_dict",
           "config_from_text", "load_config", "read_toml", "convert", "config_template",
           "json_schema", "SCHEMA_KINDS"]
