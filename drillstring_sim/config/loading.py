"""Loading: YAML files and text (a safe loader that reads YAML 1.2 floats and rejects duplicate
keys), ``dotted.key=value`` overrides, the layering of ``numerics.preset`` (docs/config.md
"Presets"), the checked :class:`SimConfig` (checker.py) and back to a raw mapping
(:func:`to_dict`).
"""

from __future__ import annotations

import copy
import dataclasses
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, overload

import yaml

from .checker import check
from .errors import ConfigError, config_error
from .lookup import default_config_path
from .schema import NUMERICS_PRESETS, SimConfig


def expand_preset(d: Mapping[str, Any], explicit: Iterable[str] | None = None) -> dict[str, Any]:
    """``d`` with ``numerics.preset`` written out: each key the preset sets
    (:data:`NUMERICS_PRESETS`) that is not in ``explicit`` takes the preset's value.

    ``explicit`` None: the keys written in ``d["numerics"]`` (a single file: its own keys win
    over its preset). An unknown or mistyped preset is left for the validation to report.
    """
    out = dict(d)
    numerics = out.get("numerics")
    if not isinstance(numerics, Mapping):
        return out
    name = numerics.get("preset")
    if not isinstance(name, str) or name not in NUMERICS_PRESETS:
        return out
    keep = set(numerics) if explicit is None else set(explicit)
    out["numerics"] = dict(numerics)
    for k, v in NUMERICS_PRESETS[name].items():
        if k not in keep:
            out["numerics"][k] = v
    return out


def _override_numerics_keys(overrides: Iterable[str]) -> set[str]:
    """The ``numerics`` keys a list of overrides sets."""
    keys: set[str] = set()
    for item in overrides:
        parts, value = _split_override(item)
        if parts[0] != "numerics":
            continue
        if len(parts) == 1 and isinstance(value, Mapping):
            keys.update(str(k) for k in value)
        elif len(parts) >= 2:
            keys.add(parts[1])
    return keys


def _layered(base: Mapping[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``base`` (one layer: its preset, then its own keys) under ``overrides`` (the next layer:
    a preset named there replaces every preset key the overrides do not set themselves)."""
    raw = _apply_to_dict(expand_preset(base), overrides)
    keys = _override_numerics_keys(overrides)
    if "preset" in keys:
        raw = expand_preset(raw, explicit=keys)
    return raw


def load_config_dict(d: Mapping[str, Any]) -> SimConfig:
    """Validate a raw mapping (as parsed from YAML) and build a :class:`SimConfig`.

    A ``numerics.preset`` is written out first (:func:`expand_preset`: keys of ``d`` win).
    """
    return check(expand_preset(d))


# --------------------------------------------------------------------------------------------
# YAML


class _Loader(yaml.SafeLoader):
    """Safe loader that reads YAML 1.2 floats such as ``2e7`` and rejects duplicate keys."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct_mapping(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        k = loader.construct_object(key_node, deep=deep)
        if k in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {k!r}", key_node.start_mark
            )
        seen.add(k)
    return loader.construct_mapping(node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def parse_yaml(text: str, source: str = "<string>") -> Any:
    """Parse YAML text with the configuration loader; errors become ConfigError."""
    try:
        return yaml.load(text, Loader=_Loader)  # _Loader is a SafeLoader
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: invalid YAML: {exc}") from exc


def read_config_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a configuration file into a raw mapping (no validation)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read configuration file: {exc}") from exc
    data = parse_yaml(text, str(p))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"{p}: the top level must be a mapping of sections, not {type(data).__name__}"
        )
    return data


# --------------------------------------------------------------------------------------------
# Overrides


def _split_override(item: str) -> tuple[list[str], Any]:
    if "=" not in item:
        raise ConfigError(f"override {item!r}: expected dotted.key=value")
    path, text = item.split("=", 1)
    parts = path.strip().split(".")
    if not all(parts):
        raise ConfigError(f"override {item!r}: empty key in the dotted path {path!r}")
    return parts, parse_yaml(text, f"override {item!r}")


def _apply_to_dict(d: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    out = copy.deepcopy(d)
    for item in overrides:
        parts, value = _split_override(item)
        node: Any = out
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            where = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                try:
                    index = int(part)
                except ValueError:
                    raise ConfigError(
                        f"override {item!r}: {where}: {part!r} is not a list index"
                    ) from None
                if not -len(node) <= index < len(node):
                    raise ConfigError(
                        f"override {item!r}: {where}: index {index} out of range; "
                        f"the list has {len(node)} entries"
                    ) from None
                if last:
                    node[index] = value
                else:
                    node = node[index]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                else:
                    if node.get(part) is None:
                        node[part] = {}
                    node = node[part]
            else:
                raise ConfigError(
                    f"override {item!r}: {'.'.join(parts[:depth])} is a value, "
                    "not a section or list"
                )
    return out


@overload
def apply_overrides(cfg: SimConfig, overrides: Iterable[str]) -> SimConfig: ...
@overload
def apply_overrides(cfg: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]: ...
def apply_overrides(cfg: SimConfig | dict[str, Any], overrides: Iterable[str]) -> Any:
    """Apply ``dotted.key=value`` overrides (values parsed as YAML).

    Given a SimConfig, returns a new, validated SimConfig; given a raw mapping, returns a new
    raw mapping (validated later by :func:`load_config_dict`). List entries are addressed by
    index: ``string.segments.0.length_m=2000``. The overrides are a layer above ``cfg``: a
    ``numerics.preset=...`` among them replaces the preset keys of ``cfg`` except those the
    overrides set themselves (docs/config.md "Presets").
    """
    overrides = list(overrides)
    if isinstance(cfg, SimConfig):
        return load_config_dict(_layered(to_dict(cfg), overrides))
    return _layered(dict(cfg), overrides)


# --------------------------------------------------------------------------------------------
# Public loading API


def load_config(
    path: str | os.PathLike[str] | None = None, overrides: Iterable[str] = ()
) -> SimConfig:
    """Load, override and validate a configuration file (None: the shipped default)."""
    p = default_config_path() if path is None else Path(path)
    overrides = list(overrides)
    raw = _layered(read_config_file(p), overrides)
    try:
        return load_config_dict(raw)
    except ConfigError as exc:
        where = f"{p} with --set {' '.join(overrides)}" if overrides else str(p)
        raise config_error(exc.errors, prefix=f"{where}: ") from None


def to_dict(cfg: Any) -> Any:
    """The raw mapping of a configuration (tuples become lists); round-trips through load."""
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, (list, tuple)):
        return [to_dict(v) for v in cfg]
    if isinstance(cfg, Mapping):
        return {k: to_dict(v) for k, v in cfg.items()}
    return cfg
