"""The checker: raw YAML data against the schema (schema.py), collecting every error with its
dotted key path, the value and what is allowed, then the constraints between keys (the list in
docs/config.md "Constraints between keys") and the embedded inputs against ``inputs``' limits.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping
from dataclasses import MISSING
from typing import Any

from .errors import config_error
from .schema import (
    NUMERICS_PRESETS,
    Range,
    SimConfig,
    _field_names,
    _hints,
    _is_optional,
    _join,
    _type_name,
)


def check(d: Mapping[str, Any]) -> SimConfig:
    """Validate a raw mapping (its ``numerics.preset`` already written out) against the schema
    and the constraints between keys, and build a :class:`SimConfig`. Raises one ConfigError
    with every problem found: first each key on its own, then, when every key is valid, the
    constraints."""
    checker = _Checker()
    cfg = checker.build(SimConfig, d, "")
    if checker.errors:
        raise config_error(checker.errors)
    errors = _cross_checks(cfg)
    if errors:
        raise config_error(errors)
    return cfg


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class _Checker:
    """Walks raw YAML data against the dataclass schema, collecting every error."""

    def __init__(self) -> None:
        self.errors: list[str] = []

    def error(self, path: str, message: str) -> None:
        self.errors.append(f"{path}: {message}")

    def convert(self, value: Any, tp: Any, path: str, meta: Mapping[str, Any]) -> Any:
        optional, inner = _is_optional(tp)
        if value is None:
            if optional:
                return None
            self.error(path, f"null is not allowed; expected {_type_name(tp, meta)}")
            return None
        tp = inner
        unit = meta.get("unit", "-")
        unit_text = "" if unit in ("-", "") else f" {unit}"
        in_unit = "" if unit in ("-", "") else f" in {unit}"
        if dataclasses.is_dataclass(tp):
            return self.build(tp, value, path)
        origin = typing.get_origin(tp)
        if origin is tuple:
            return self._sequence(value, tp, path, meta)
        if origin is dict:
            return self._mapping(value, tp, path, meta)
        if tp is bool:
            if not isinstance(value, bool):
                self.error(
                    path,
                    f"{_show(value)} has type {type(value).__name__}; "
                    "expected boolean (true or false)",
                )
                return None
            return value
        if tp is str:
            if not isinstance(value, str) or not value:
                self.error(
                    path,
                    f"{_show(value)} has type {type(value).__name__}; "
                    "expected a non-empty string"
                    + (f" (one of {', '.join(meta['choices'])})" if meta.get("choices") else ""),
                )
                return None
            choices = meta.get("choices")
            if choices and value not in choices:
                self.error(path, f"{_show(value)} is not allowed; allowed: {', '.join(choices)}")
                return None
            return value
        if tp in (float, int):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                self.error(
                    path,
                    f"{_show(value)} has type {type(value).__name__}; "
                    f"expected {_type_name(tp)}{in_unit}",
                )
                return None
            if tp is int and not isinstance(value, int):
                self.error(path, f"{_show(value)} is not an integer; expected integer")
                return None
            if not math.isfinite(value):
                self.error(
                    path,
                    f"{_show(value)} is not finite; expected a finite {_type_name(tp)}{in_unit}",
                )
                return None
            rng: Range | None = meta.get("range")
            if rng is not None and not rng.contains(value):
                self.error(path, f"{_show(value)} is out of range; allowed {rng}{unit_text}")
                return None
            return float(value) if tp is float else int(value)
        raise TypeError(f"unsupported schema type {tp!r} at {path}")  # a bug in the schema

    def _sequence(self, value: Any, tp: Any, path: str, meta: Mapping[str, Any]) -> Any:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            self.error(
                path, f"{_show(value)} has type {type(value).__name__}; expected {_type_name(tp)}"
            )
            return None
        if len(args) == 2 and args[1] is Ellipsis:
            if len(value) < meta.get("min_items", 0):
                self.error(
                    path,
                    f"{_show(value)} has {len(value)} entries; "
                    f"expected at least {meta['min_items']}",
                )
                return None
            item_meta = {} if dataclasses.is_dataclass(args[0]) else meta
            return tuple(
                self.convert(v, args[0], f"{path}.{i}", item_meta) for i, v in enumerate(value)
            )
        if len(value) != len(args):
            self.error(path, f"{_show(value)} has {len(value)} entries; expected {_type_name(tp)}")
            return None
        return tuple(
            self.convert(v, a, f"{path}.{i}", meta)
            for i, (v, a) in enumerate(zip(value, args, strict=True))
        )

    def _mapping(self, value: Any, tp: Any, path: str, meta: Mapping[str, Any]) -> Any:
        _, item_tp = typing.get_args(tp)
        if not isinstance(value, Mapping):
            self.error(
                path, f"{_show(value)} has type {type(value).__name__}; expected {_type_name(tp)}"
            )
            return None
        if len(value) < meta.get("min_items", 0):
            self.error(path, f"has {len(value)} entries; expected at least {meta['min_items']}")
            return None
        out: dict[str, Any] = {}
        for name, item in value.items():
            if not isinstance(name, str) or not name:
                self.error(f"{path}.{name}", "names must be non-empty strings")
                continue
            out[name] = self.convert(item, item_tp, f"{path}.{name}", {})
        return out

    def build(self, cls: Any, value: Any, path: str) -> Any:
        where = path or "top level"
        if not isinstance(value, Mapping):
            self.error(
                where,
                f"{_show(value)} has type {type(value).__name__}; "
                f"expected a mapping with keys {', '.join(_field_names(cls))}",
            )
            return None
        hints = _hints(cls)
        names = _field_names(cls)
        for k, v in value.items():
            if k not in names:
                self.error(
                    _join(path, str(k)),
                    f"unknown key (value {_show(v)}); allowed keys here: {', '.join(names)}",
                )
        kwargs: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            sub = _join(path, f.name)
            if f.name not in value:
                if f.default is MISSING and f.default_factory is MISSING:
                    self.error(
                        sub, f"missing required key ({_type_name(hints[f.name], f.metadata)})"
                    )
                continue
            kwargs[f.name] = self.convert(value[f.name], hints[f.name], sub, f.metadata)
        if self.errors:
            return None
        return cls(**kwargs)


def _cross_checks(cfg: SimConfig) -> list[str]:
    """Constraints between keys, checked once every key is valid on its own."""
    errors: list[str] = []
    s = cfg.string
    for i, seg in enumerate(s.segments):
        p = f"string.segments.{i}"
        if not seg.id_m < seg.od_m:
            errors.append(
                f"{p}.id_m: {seg.id_m!r} must be smaller than od_m = {seg.od_m!r}; "
                f"allowed [0, {seg.od_m!r})"
            )
        if seg.material not in s.materials:
            errors.append(
                f"{p}.material: {seg.material!r} is not defined; allowed: "
                f"{', '.join(s.materials)} (keys of string.materials)"
            )
        if not seg.od_m < cfg.well.hole_diameter_m:
            errors.append(
                f"well.hole_diameter_m: {cfg.well.hole_diameter_m!r} must exceed every "
                f"segment od_m; {p}.od_m = {seg.od_m!r}"
            )
    for name, mat in s.materials.items():
        if not mat.shear_modulus_pa < mat.youngs_modulus_pa:
            errors.append(
                f"string.materials.{name}.shear_modulus_pa: "
                f"{mat.shear_modulus_pa!r} must be smaller than youngs_modulus_pa = "
                f"{mat.youngs_modulus_pa!r}"
            )
    total = sum(seg.length_m for seg in s.segments)
    if not total > cfg.well.water_depth_m:
        errors.append(
            f"well.water_depth_m: {cfg.well.water_depth_m!r} must be smaller than the "
            f"string length (sum of string.segments.*.length_m = {total!r})"
        )
    zones = cfg.sea.drag_zones
    for i in range(1, len(zones)):
        if not zones[i].to_depth_m > zones[i - 1].to_depth_m:
            errors.append(
                f"sea.drag_zones.{i}.to_depth_m: {zones[i].to_depth_m!r} must exceed "
                f"the previous zone's {zones[i - 1].to_depth_m!r} (ascending)"
            )
    if zones[-1].to_depth_m < cfg.well.water_depth_m:
        errors.append(
            f"sea.drag_zones.{len(zones) - 1}.to_depth_m: {zones[-1].to_depth_m!r} "
            f"must be >= well.water_depth_m = {cfg.well.water_depth_m!r} (zones must "
            "cover the water depth)"
        )
    lim = cfg.compensator.stroke_limits_m
    if lim is not None and not lim[0] < 0.0 < lim[1]:
        errors.append(f"compensator.stroke_limits_m: {list(lim)!r} must satisfy min < 0 < max")
    br = cfg.bit_rock
    if br.coulomb_friction > br.static_friction:
        errors.append(
            f"bit_rock.coulomb_friction: {br.coulomb_friction!r} must be <= "
            f"static_friction = {br.static_friction!r}"
        )
    dw = cfg.drawworks
    lo, hi = dw.travel_range_m
    if not lo < hi:
        errors.append(
            f"drawworks.travel_range_m: {list(dw.travel_range_m)!r} must satisfy lowest < highest"
        )
    elif not lo <= dw.initial_position_m <= hi:
        errors.append(
            f"drawworks.initial_position_m: {dw.initial_position_m!r} is outside "
            f"drawworks.travel_range_m; allowed [{lo!r}, {hi!r}]"
        )
    if dw.block_velocity_m_s != 0.0 and not dw.enabled:
        errors.append(
            f"drawworks.block_velocity_m_s: {dw.block_velocity_m_s!r} has no effect: "
            "drawworks.enabled is false (the paper's fixed top); enable the drawworks or "
            "remove the velocity"
        )
    if abs(dw.block_velocity_m_s) > dw.speed_limit_m_s:
        errors.append(
            f"drawworks.block_velocity_m_s: {dw.block_velocity_m_s!r} is beyond "
            f"drawworks.speed_limit_m_s = {dw.speed_limit_m_s!r}; allowed "
            f"[{-dw.speed_limit_m_s!r}, {dw.speed_limit_m_s!r}]"
        )
    d = cfg.damping
    if not d.mode_j > d.mode_i:
        errors.append(f"damping.mode_j: {d.mode_j!r} must exceed mode_i = {d.mode_i!r}")
    n = cfg.numerics
    if n.preset is not None:
        # the keys in which the preset differs from the default numerics (``reference``): it
        # has no effect when every one of them is set explicitly to another value
        preset = {
            k: v
            for k, v in NUMERICS_PRESETS[n.preset].items()
            if v != NUMERICS_PRESETS["reference"][k]
        }
        if preset and all(getattr(n, k) != v for k, v in preset.items()):
            given = ", ".join(f"numerics.{k} = {getattr(n, k)!r}" for k in preset)
            wanted = ", ".join(f"{k} {v!r}" for k, v in preset.items())
            errors.append(
                f"numerics.preset: {n.preset!r} has no effect: {given} are set explicitly and "
                f"win over it; remove them to get the preset's {wanted}, or remove the preset"
            )
    ratio = n.output_period_s / n.dt_s
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * ratio:
        errors.append(
            f"numerics.output_period_s: {n.output_period_s!r} must be a whole multiple "
            f"(>= 1) of numerics.dt_s = {n.dt_s!r} (ratio {ratio!r})"
        )
    if n.record_length_s < n.output_period_s:
        errors.append(
            f"numerics.record_length_s: {n.record_length_s!r} must be >= "
            f"output_period_s = {n.output_period_s!r}"
        )
    errors += _input_checks(cfg)
    if n.monitor_depth_m > total:
        errors.append(
            f"numerics.monitor_depth_m: {n.monitor_depth_m!r} is below the bit; "
            f"allowed [0, {total!r}] (string length)"
        )
    return errors


def _input_checks(cfg: SimConfig) -> list[str]:
    """The embedded platform motion and rotary speed within the physical ranges and slew
    limits of ``inputs`` (the same limits a controller's inputs are held to)."""
    ip = cfg.inputs
    hv = cfg.platform.heave
    w = 2.0 * math.pi / hv.period_s
    dr = cfg.platform.drift
    wd = 2.0 * math.pi / dr.period_s
    drift_lim = ip.drift_limit_fraction_of_depth * cfg.well.water_depth_m
    rot = cfg.top_drive.rotary_speed_rad_s
    # (key, value, what it gives, unit, limit key, limit, largest allowed value of the key)
    checks = [
        ("platform.heave.amplitude_m", hv.amplitude_m, hv.amplitude_m, "m",
         "inputs.heave_limit_m", ip.heave_limit_m, ip.heave_limit_m),
        ("platform.heave.amplitude_m", hv.amplitude_m, w * hv.amplitude_m, "m/s",
         "inputs.heave_speed_limit_m_s", ip.heave_speed_limit_m_s, ip.heave_speed_limit_m_s / w),
        ("platform.heave.amplitude_m", hv.amplitude_m, w * w * hv.amplitude_m, "m/s^2",
         "inputs.heave_acceleration_limit_m_s2", ip.heave_acceleration_limit_m_s2,
         ip.heave_acceleration_limit_m_s2 / (w * w)),
        ("platform.drift.amplitude_m", dr.amplitude_m, abs(dr.mean_m) + dr.amplitude_m, "m",
         "inputs.drift_limit_fraction_of_depth x well.water_depth_m", drift_lim,
         drift_lim - abs(dr.mean_m)),
        ("platform.drift.amplitude_m", dr.amplitude_m, wd * dr.amplitude_m, "m/s",
         "inputs.drift_speed_limit_m_s", ip.drift_speed_limit_m_s, ip.drift_speed_limit_m_s / wd),
        ("platform.drift.amplitude_m", dr.amplitude_m, wd * wd * dr.amplitude_m, "m/s^2",
         "inputs.drift_acceleration_limit_m_s2", ip.drift_acceleration_limit_m_s2,
         ip.drift_acceleration_limit_m_s2 / (wd * wd)),
        ("top_drive.rotary_speed_rad_s", rot, abs(rot), "rad/s",
         "inputs.rotary_speed_limit_rad_s", ip.rotary_speed_limit_rad_s,
         ip.rotary_speed_limit_rad_s),
    ]  # fmt: skip
    labels = {"m": "reaches", "m/s": "needs a speed of", "m/s^2": "needs an acceleration of"}
    errors: list[str] = []
    for path, value, derived, unit, limit_key, limit, allowed in checks:
        if derived > limit * (1.0 + 1e-12):
            key_unit = "rad/s" if path.startswith("top_drive") else "m"
            lo = -allowed if path.startswith("top_drive") else 0.0
            errors.append(
                f"{path}: {value!r} {labels.get(unit, 'reaches')} {derived:.4g} {unit}, beyond "
                f"{limit_key} = {limit:.4g} {unit}; allowed [{lo:.4g}, {max(allowed, 0.0):.4g}] "
                f"{key_unit} here"
            )
    return errors
