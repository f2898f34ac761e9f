"""Task registry: `make(name, num_envs, device, **overrides)` and `list()`.

A task is a function returning a fresh `LocomotionCfg`. Overrides are dotted keys
(`make("a1", **{"rewards.torques": -2e-4})`) or nested dicts (`rewards={"torques": -2e-4}`);
an unknown key raises a KeyError that names the closest valid keys.
"""

from __future__ import annotations

import builtins
import dataclasses
import difflib
import types
import typing
from collections.abc import Callable
from typing import Any

from .config import LocomotionCfg, resolve_timing, validate

_TASKS: dict[str, Callable[[], LocomotionCfg]] = {}
_TRAIN_DEFAULTS: dict[str, dict[str, Any]] = {}

# short top-level spellings accepted by make() / get_cfg()
ALIASES = {"policy_hz": "sim.policy_hz", "seed": "env.seed", "num_envs": "env.num_envs"}


def register(name: str, cfg_fn: Callable[[], LocomotionCfg], train_defaults: dict[str, Any] | None = None) -> None:
    """Register a task; `cfg_fn()` must return a new config every call.

    `train_defaults` are dotted training keys (`policy.actor_hidden_dims`, `ppo.learning_rate`, ...)
    that tools/train.py uses for this task unless the command line sets them.
    """
    if name in _TASKS:
        raise ValueError(f"task {name!r} is already registered")
    _TASKS[name] = cfg_fn
    _TRAIN_DEFAULTS[name] = dict(train_defaults or {})


def train_defaults(name: str) -> dict[str, Any]:
    """The task's training defaults (dotted keys); {} for an unknown task."""
    return dict(_TRAIN_DEFAULTS.get(name, {}))


def list() -> builtins.list[str]:  # noqa: A001 - the issue names it tasks.list()
    """Names of the registered tasks, sorted."""
    return sorted(_TASKS)


def get_cfg(name: str, **overrides: Any) -> LocomotionCfg:
    """The resolved, validated config of task `name` with `overrides` applied."""
    if name not in _TASKS:
        close = difflib.get_close_matches(name, _TASKS, n=3)
        hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
        raise KeyError(f"unknown task {name!r}{hint}; registered tasks: {', '.join(list())}")
    cfg = _TASKS[name]()
    apply_overrides(cfg, {ALIASES.get(k, k): v for k, v in overrides.items()})
    resolve_timing(cfg)
    validate(cfg)
    return cfg


def make(name: str, num_envs: int | None = None, device: str | None = None, **overrides: Any):
    """Build the environment of task `name` (a `tasks.LocomotionEnv`)."""
    from .env import LocomotionEnv  # noqa: PLC0415 - keeps `import tasks` light (no Newton import)

    if num_envs is not None:
        overrides["env.num_envs"] = num_envs
    cfg = get_cfg(name, **overrides)
    return LocomotionEnv(cfg, device=device)


def valid_keys(obj: Any, prefix: str = "") -> builtins.list[str]:
    """Every dotted key of a config dataclass (nested groups and dict-valued fields included)."""
    keys = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        keys.append(prefix + f.name)
        if dataclasses.is_dataclass(value):
            keys.extend(valid_keys(value, prefix + f.name + "."))
        elif isinstance(value, dict):
            keys.extend(f"{prefix}{f.name}.{k}" for k in value)
    return keys


def _coerce_declared(key: str, declared: Any, new: Any) -> Any:
    """An override checked against the field's declared type, where its present value cannot tell (`njmax:
    int | None = None` now None, or a null aimed at any field): null only where the type admits None; otherwise
    the one non-None member of a bool, int, float or str type (other types are taken as given)."""
    union = typing.get_origin(declared) in (typing.Union, types.UnionType)  # not tuple[float]'s arguments
    members = [t for t in typing.get_args(declared) if t is not type(None)] if union else [declared]
    takes_null = union and len(members) < len(typing.get_args(declared))
    if new is None:
        if not takes_null and declared in (bool, int, float, str):
            raise TypeError(f"override {key!r} expects {declared.__name__}, got null")
        return new
    if len(members) != 1 or members[0] not in (bool, int, float, str):
        return new
    kind = members[0]
    if kind is float and isinstance(new, int) and not isinstance(new, bool):
        return float(new)
    if kind is int and isinstance(new, float) and new.is_integer():
        return int(new)
    if not isinstance(new, kind) or (kind is not bool and isinstance(new, bool)):
        raise TypeError(f"override {key!r} expects {kind.__name__}{' or null' if takes_null else ''}, got {new!r}")
    return new


def _coerce(key: str, old: Any, new: Any) -> Any:
    if isinstance(old, bool) and not isinstance(new, bool):
        raise TypeError(f"override {key!r} expects a bool, got {new!r}")
    if isinstance(old, float) and isinstance(new, int) and not isinstance(new, bool):
        return float(new)
    if isinstance(old, tuple) and isinstance(new, builtins.list):
        return tuple(new)
    if isinstance(old, int) and not isinstance(old, bool) and isinstance(new, float):
        if not new.is_integer():
            raise TypeError(f"override {key!r} expects an int, got {new!r}")
        return int(new)
    return new


def apply_overrides(cfg: LocomotionCfg, overrides: dict[str, Any]) -> None:
    """Set config fields in place from dotted keys or nested dicts."""
    flat: dict[str, Any] = {}

    def flatten(prefix: str, value: Any, target: Any) -> None:
        # nested dicts address nested dataclasses; a dict aimed at a dict-valued field replaces it
        if isinstance(value, dict) and dataclasses.is_dataclass(target):
            for k, v in value.items():
                sub = getattr(target, k, None) if hasattr(target, k) else None
                flatten(f"{prefix}.{k}" if prefix else k, v, sub)
        else:
            flat[prefix] = value

    for key, value in overrides.items():
        target = cfg
        for part in key.split("."):
            target = getattr(target, part, None) if dataclasses.is_dataclass(target) else None
        flatten(key, value, target)

    valid = valid_keys(cfg)
    for key, value in flat.items():
        parts = key.split(".")
        obj: Any = cfg
        for i, part in enumerate(parts):
            last = i == len(parts) - 1
            if isinstance(obj, dict):
                if last:
                    obj[part] = value
                    break
                if part not in obj:
                    raise KeyError(f"unknown override key {key!r}: {'.'.join(parts[: i + 1])!r} is not set")
                obj = obj[part]
                continue
            if not dataclasses.is_dataclass(obj) or part not in {f.name for f in dataclasses.fields(obj)}:
                close = difflib.get_close_matches(key, valid, n=3, cutoff=0.5)
                hint = f"; closest valid keys: {', '.join(close)}" if close else ""
                raise KeyError(f"unknown override key {key!r}{hint}")
            if last:
                old = getattr(obj, part)
                if dataclasses.is_dataclass(old) and not dataclasses.is_dataclass(value):
                    raise TypeError(f"override {key!r} names a config group; set its fields instead")
                if old is None or value is None:
                    value = _coerce_declared(key, typing.get_type_hints(type(obj)).get(part), value)
                else:
                    value = _coerce(key, old, value)
                setattr(obj, part, value)
            else:
                obj = getattr(obj, part)
