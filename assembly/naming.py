"""Name policies: prefixes and letter case for link and joint names."""

from __future__ import annotations

import re
from collections.abc import Mapping

__all__ = ["CASE_MODES", "normalize_name_case", "apply_case", "validate_prefix", "NameRegistry"]

#: Accepted case modes; ``none`` is the legacy alias of ``original``.
CASE_MODES = ("upper", "lower", "original", "none")

_PREFIX = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


def normalize_name_case(value: object) -> dict[str, str]:
    """Validate a ``{'joint': mode, 'link': mode}`` dict and return it with ``none`` -> ``original``.

    Raises ``ValueError`` for a non-dict, missing or extra keys, or an unknown mode.
    """
    if not isinstance(value, Mapping):
        raise ValueError(
            f"name_case must be a dict with keys 'joint' and 'link', got {type(value).__name__}."
        )
    keys = set(value)
    if keys != {"joint", "link"}:
        raise ValueError(
            f"name_case must have exactly the keys 'joint' and 'link', got {sorted(map(str, keys))}."
        )
    out = {}
    for key in ("joint", "link"):
        mode = value[key]
        if not isinstance(mode, str) or mode.lower() not in CASE_MODES:
            raise ValueError(
                f"name_case['{key}'] = {mode!r} is not a case mode; use one of {', '.join(CASE_MODES)}."
            )
        mode = mode.lower()
        out[key] = "original" if mode == "none" else mode
    return out


def apply_case(name: str, mode: str) -> str:
    """``name`` in the case ``mode`` (``upper``, ``lower`` or ``original``)."""
    if mode == "upper":
        return name.upper()
    if mode == "lower":
        return name.lower()
    return name


def validate_prefix(component: str, prefix: object) -> str | None:
    """Return a valid prefix (None or a name-safe string); ``ValueError`` otherwise.

    An empty string means no prefix.
    """
    if prefix is None:
        return None
    if not isinstance(prefix, str):
        raise ValueError(
            f"prefix for '{component}' must be a string or None, got {type(prefix).__name__}."
        )
    if prefix == "":
        return None
    if not _PREFIX.match(prefix):
        raise ValueError(
            f"prefix {prefix!r} for '{component}' is malformed; use letters, digits, '_' or '-', "
            "starting with a letter or '_' (e.g. 'left_')."
        )
    return prefix


class NameRegistry:
    """Hands out names that are unique within one namespace (links, or joints)."""

    def __init__(self) -> None:
        self.used: set[str] = set()

    def claim(self, wanted: str, fallback_prefix: str, mode: str) -> str:
        """Return ``wanted`` if free, else ``fallback_prefix + wanted`` (cased), then ``_2``, ``_3``."""
        if wanted not in self.used:
            self.used.add(wanted)
            return wanted
        base = apply_case(f"{fallback_prefix}{wanted}", mode)
        cand, n = base, 1
        while cand in self.used:
            n += 1
            cand = f"{base}_{n}"
        self.used.add(cand)
        return cand
