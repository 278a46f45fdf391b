"""``configclass``: dataclasses with copy/replace/to_dict/validate.

Configs are plain dataclasses.  ``@configclass`` adds

* ``copy(**kw)``: a deep copy with some fields changed,
* ``replace(**kw)``: the same (kept for API parity with the reference),
* ``to_dict()``: a recursive plain-``dict`` view (nested configs, tuples, numpy scalars),
* ``validate(prefix='') -> list[str]``: names of fields still ``MISSING`` (recursively),

and runs the class's own ``__post_init__`` checks, which raise :class:`ConfigError`
(a ``ValueError``) for nonsense values.
"""
from __future__ import annotations

import copy as _copy
import dataclasses
import math
from typing import Any

from .errors import ConfigError

MISSING = dataclasses.MISSING

__all__ = ["configclass", "MISSING", "validate_config", "to_dict", "is_configclass"]


def is_configclass(obj: Any) -> bool:
    """True for an instance or class decorated with :func:`configclass`."""
    return dataclasses.is_dataclass(obj) and getattr(obj, "__graspkit_config__", False)


def _to_plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _to_plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_plain(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return value.tolist()
    return value


def to_dict(cfg: Any) -> dict:
    """Recursive plain-dict view of a config (``TypeError`` for a non-config)."""
    if not dataclasses.is_dataclass(cfg) or isinstance(cfg, type):
        raise TypeError(f"to_dict() expects a config instance, got {type(cfg).__name__}")
    return _to_plain(cfg)


def validate_config(cfg: Any, prefix: str = "") -> list[str]:
    """Names (dotted, with ``prefix``) of the fields that are still ``MISSING``.

    Raises ``TypeError`` when ``cfg`` is not a config instance.
    """
    if not dataclasses.is_dataclass(cfg) or isinstance(cfg, type):
        raise TypeError(f"validate() expects a config instance, got {type(cfg).__name__}")
    missing: list[str] = []
    for f in dataclasses.fields(cfg):
        name = f"{prefix}.{f.name}" if prefix else f.name
        value = getattr(cfg, f.name, MISSING)
        if value is MISSING:
            missing.append(name)
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            missing.extend(validate_config(value, name))
    return missing


def _copy_cfg(self, **kw):
    unknown = set(kw) - {f.name for f in dataclasses.fields(self)}
    if unknown:
        raise ConfigError(
            f"{type(self).__name__} has no field(s) {sorted(unknown)}; "
            f"known fields: {[f.name for f in dataclasses.fields(self)]}"
        )
    new = _copy.deepcopy(self)
    for key, value in kw.items():
        object.__setattr__(new, key, value)
    post = getattr(new, "__post_init__", None)
    if post is not None:
        post()
    return new


def configclass(cls=None, **dataclass_kwargs):
    """Decorate a class as a config dataclass (see module doc).

    Mutable defaults (other configs, lists) may be given directly as class attributes;
    they are turned into ``default_factory`` copies so instances never share them.
    """

    def wrap(klass):
        for name, annotation in list(getattr(klass, "__annotations__", {}).items()):
            default = klass.__dict__.get(name, MISSING)
            if default is not MISSING and not isinstance(default, dataclasses.Field):
                if dataclasses.is_dataclass(default) or isinstance(default, (list, dict, set)):
                    setattr(
                        klass,
                        name,
                        dataclasses.field(default_factory=lambda d=default: _copy.deepcopy(d)),
                    )
        dc = dataclasses.dataclass(klass, **dataclass_kwargs)
        dc.__graspkit_config__ = True
        dc.copy = _copy_cfg
        dc.replace = _copy_cfg
        dc.to_dict = to_dict
        dc.validate = validate_config
        return dc

    if cls is None:
        return wrap
    return wrap(cls)


# --- small checks shared by the configs' __post_init__ --------------------------------------

def check_positive(cfg: Any, *names: str, allow_zero: bool = False) -> None:
    """Raise :class:`ConfigError` unless each named field is a finite number > 0 (or >= 0)."""
    for name in names:
        value = getattr(cfg, name)
        if value is MISSING:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{type(cfg).__name__}.{name} must be a finite number, got {value!r}")
        if value < 0 or (value == 0 and not allow_zero):
            bound = ">= 0" if allow_zero else "> 0"
            raise ConfigError(f"{type(cfg).__name__}.{name} must be {bound}, got {value!r}")


def check_int(cfg: Any, *names: str, minimum: int = 1) -> None:
    """Raise :class:`ConfigError` unless each named field is an int >= ``minimum``."""
    for name in names:
        value = getattr(cfg, name)
        if value is MISSING:
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ConfigError(
                f"{type(cfg).__name__}.{name} must be an integer >= {minimum}, got {value!r}"
            )


def check_angle(cfg: Any, *names: str, maximum: float = math.pi / 2) -> None:
    """Raise :class:`ConfigError` unless each named angle (radians) is in (0, maximum]."""
    check_positive(cfg, *names)
    for name in names:
        value = getattr(cfg, name)
        if value is not MISSING and value > maximum:
            raise ConfigError(
                f"{type(cfg).__name__}.{name} is an angle in radians and must be <= {maximum:.4f}, "
                f"got {value!r} (did you pass degrees?)"
            )
