"""Checks of configuration values that a type cannot express, each refusing a bad value
with a one-line :class:`ConfigError` that names the key, the value and what is allowed.
Used by :mod:`esnsweep.runtime.config` and by every study's ``check``."""

from __future__ import annotations

import math
import os
from pathlib import Path


class ConfigError(ValueError):
    """A user mistake in the configuration; the message is one line."""


class MissingInput(ConfigError):
    """A template's input not given yet (the data task's file or source): an error for a
    run, a note for a dry run, which still shows the grid."""


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def number_list(key, values, *, low=None, high=None, low_open=False, integer=False, what="",
                 unique=True):
    if not isinstance(values, (list, tuple)):
        raise ConfigError(f"{key}={values!r} must be a list, e.g. {key}='[1,2]'")
    if len(values) == 0:
        raise ConfigError(f"{key}=[] is empty; give at least one value")
    for v in values:
        if integer and not is_int(v):
            raise ConfigError(f"{key} value {v!r} is not an integer; allowed: {what}")
        if not is_number(v):
            raise ConfigError(f"{key} value {v!r} is not a finite number; allowed: {what}")
        if low is not None and (v < low or (low_open and v == low)):
            raise ConfigError(f"{key} value {v!r} is out of range; allowed: {what}")
        if high is not None and v > high:
            raise ConfigError(f"{key} value {v!r} is out of range; allowed: {what}")
    dupes = sorted({v for v in values if list(values).count(v) > 1})
    if unique and dupes:
        raise ConfigError(f"{key} has duplicate values {dupes}; each value may appear once")
    return [int(v) if integer else float(v) for v in values]


def integer(key, v, *, low, what=None):
    if not is_int(v) or v < low:
        raise ConfigError(f"{key}={v!r} must be an integer >= {low}" + (f" ({what})" if what else ""))
    return int(v)


def number(key, v, *, low=None, low_open=False, what=""):
    if not is_number(v) or (low is not None and (v < low or (low_open and v == low))):
        raise ConfigError(f"{key}={v!r} is not allowed; allowed: {what}")
    return float(v)


def boolean(key, v):
    if not isinstance(v, bool):
        raise ConfigError(f"{key}={v!r} must be true or false")
    return v


def choice(key, v, allowed):
    if v not in allowed:
        raise ConfigError(f"{key}={v!r} is not one of {', '.join(allowed)}")
    return v


def writable_dir(key, path: Path) -> Path:
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{key}={str(path)!r} is a file; give a folder")
    probe = path
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"{key}={str(path)!r} is not writable (checked {str(probe)!r})")
    return path


def range_text(v) -> str:
    """An axis's values as the user writes them: ``[0.1, 0.2]`` or ``{low: 0.1, high: 1}``."""
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {str(x).lower() if isinstance(x, bool) else x}"
                               for k, x in v.items()) + "}"
    return "[" + ", ".join(f"{x:g}" if is_number(x) else repr(x) for x in v) + "]"
