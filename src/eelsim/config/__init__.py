"""Layer 9, configuration files: the TOML schema (:mod:`.schema`), the kinds of values (:mod:`.values`) and
the builders of model, gait and run options (:mod:`.build`)."""

from .build import (
    PRESETS,
    driver_from_config,
    dump_toml,
    gait_from_config,
    gait_period,
    load_config,
    load_preset,
    model_from_config,
    preset_text,
    schema_markdown,
    sim_options,
)
from .schema import CHECKS, MOVED, SCHEMA, resolve_config
from .values import Key

__all__ = ["PRESETS", "driver_from_config", "dump_toml", "gait_from_config", "gait_period", "load_config",
           "load_preset", "model_from_config", "preset_text", "schema_markdown", "sim_options", "CHECKS", "MOVED",
           "SCHEMA", "resolve_config", "Key"]
