"""Configuration: YAML loading, validation and look-up of the shipped configuration files.

A configuration is a tree of frozen dataclasses whose attribute names equal the YAML keys
(``docs/architecture.md``, ``docs/config.md``). Every value is checked once, at load: an unknown
key, a missing required key, a wrong type, a value outside its physical range or an inconsistent
combination raises one :class:`ConfigError` that names the dotted key path, the value and the
allowed range or type. Every key has a default equal to ``config/default.yaml`` except
``string.segments`` and ``string.materials``, which describe the string and must be given.

Public API (every name is importable from here; the modules are the package's own business)::

    load_config(path | None, overrides=()) -> SimConfig      # None: the shipped default
    load_config_dict(d) -> SimConfig
    to_dict(cfg) -> dict                                      # round-trips through load
    apply_overrides(cfg_or_dict, ["numerics.dt_s=0.002", ...])
    default_config_path() -> Path; cases_dir() -> Path; config_dir() -> Path
    schema_markdown() -> str                                  # the text of docs/config.md

The room: ``errors.py`` (ConfigError), ``schema.py`` (the sections, each key's unit, meaning,
range and default; the presets), ``checker.py`` (raw data against the schema, every error
collected; the constraints between keys), ``loading.py`` (YAML, overrides, presets, to_dict),
``lookup.py`` (where default.yaml, cases/, sweeps/ and scenarios/ are: source tree, ament index,
pip prefix), ``docs.py`` (docs/config.md), ``__main__.py`` (``python -m drillstring_sim.config``).

What it may import: the standard library and PyYAML, nothing of drillstring_sim. It sits below
every layer that reads a configuration: the model takes a :class:`SimConfig` (duck-typed, it
imports nothing from here), and the runner, the node and its replay, analysis, sweep,
validation, hil and the bench tools load, check and look up through this package.
"""

from .docs import schema_markdown
from .errors import ConfigError
from .loading import (
    apply_overrides,
    expand_preset,
    load_config,
    load_config_dict,
    parse_yaml,
    read_config_file,
    to_dict,
)
from .lookup import CONFIG_DIR_ENV, PACKAGE, cases_dir, config_dir, default_config_path
from .schema import (
    NUMERICS_PRESETS,
    PRESET_KEYS,
    BitRockConfig,
    CompensatorConfig,
    Current,
    DampingConfig,
    DragZone,
    DrawworksConfig,
    Drift,
    FluidsConfig,
    Heave,
    InputsConfig,
    Material,
    NumericsConfig,
    PenetrationConfig,
    PlatformConfig,
    Range,
    SeaConfig,
    Segment,
    SensorsConfig,
    SimConfig,
    StringConfig,
    TopDriveConfig,
    Waves,
    WellConfig,
    key,
)

__all__ = [
    "CONFIG_DIR_ENV",
    "NUMERICS_PRESETS",
    "PACKAGE",
    "PRESET_KEYS",
    "BitRockConfig",
    "CompensatorConfig",
    "ConfigError",
    "Current",
    "DampingConfig",
    "DragZone",
    "DrawworksConfig",
    "Drift",
    "FluidsConfig",
    "Heave",
    "InputsConfig",
    "Material",
    "NumericsConfig",
    "PenetrationConfig",
    "PlatformConfig",
    "Range",
    "SeaConfig",
    "Segment",
    "SensorsConfig",
    "SimConfig",
    "StringConfig",
    "TopDriveConfig",
    "Waves",
    "WellConfig",
    "apply_overrides",
    "cases_dir",
    "config_dir",
    "default_config_path",
    "expand_preset",
    "key",
    "load_config",
    "load_config_dict",
    "parse_yaml",
    "read_config_file",
    "schema_markdown",
    "to_dict",
]
