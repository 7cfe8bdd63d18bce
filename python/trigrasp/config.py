"""Layered configurations: the one merge, the checks before the native core, JSON text.

A configuration is nested tables (dicts) of values. Wherever configurations are layered - the
defaults, a policy's ``config.toml``, ``trigrasp evaluate --config``, ``trigrasp train --set``,
a resumed run's ``config.json`` - the layers are combined by :func:`merge`: tables merge key
by key at every depth, anything else (a list, a number, a string) replaces what was there.

The native core takes a configuration as JSON text. Python's ``json.dumps`` writes ``NaN``
and ``Infinity``, which are not JSON, so :func:`to_json` first walks the configuration and
refuses a value that is not finite (or not JSON at all) by its key path; :func:`parse_object`
reads a configuration given as JSON text on the command line the same way.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Mapping
from typing import Any


class ConfigError(ValueError):
    """A configuration is invalid: the message names the key path, the value and what is allowed."""


def merge(base: Mapping[str, Any], *layers: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with each of ``layers`` merged over it in turn (the last wins).

    Tables (mappings) merge key by key at every depth; any other value, lists included,
    replaces the one below it. The inputs are left unchanged.
    """
    out = copy.deepcopy(dict(base))
    for layer in layers:
        for key, value in layer.items():
            below = out.get(key)
            if isinstance(value, Mapping) and isinstance(below, Mapping):
                out[key] = merge(below, value)
            else:
                out[key] = copy.deepcopy(value)
    return out


def _kind(value: object) -> str:
    """What kind of JSON value ``value`` is, in words."""
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if value is None:
        return "null"
    return f"a {type(value).__name__}"


def check_values(config: object, path: str = "") -> None:
    """Refuses a value that JSON cannot carry exactly, naming its key path.

    Numbers must be finite (``grasp.force = nan: expected a finite number``); tables need
    string keys; anything but tables, lists, strings, numbers, booleans and None is refused.
    ``path`` is the key path of ``config`` itself (empty: the whole configuration).
    """
    where = path or "the configuration"
    if isinstance(config, Mapping):
        for key, value in config.items():
            if not isinstance(key, str):
                raise ConfigError(f"{where}: key {key!r}: expected a string key")
            check_values(value, f"{path}.{key}" if path else key)
    elif isinstance(config, list | tuple):
        for i, value in enumerate(config):
            check_values(value, f"{path}[{i}]")
    elif isinstance(config, float):
        if not math.isfinite(config):
            raise ConfigError(f"{where} = {config!r}: expected a finite number")
    elif config is not None and not isinstance(config, str | int):
        raise ConfigError(
            f"{where} = {config!r}: expected a number, a string, a boolean, a list or a table,"
            f" got {_kind(config)}"
        )


def to_json(config: Mapping[str, Any] | None) -> str:
    """``config`` as the JSON text the native core reads, after :func:`check_values`."""
    config = config or {}
    check_values(config)
    return json.dumps(config, allow_nan=False)


def parse_object(text: str) -> dict[str, Any]:
    """A configuration given as JSON text: it must be an object with finite numbers.

    Raises :class:`ConfigError` naming what is wrong: not JSON (with the position), not an
    object (``expected a JSON object, got a list``), or the key path of a non-finite number.
    """
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise ConfigError(f"not JSON: {e}") from e
    if not isinstance(value, dict):
        raise ConfigError(f"expected a JSON object, got {_kind(value)}: {text.strip()[:80]}")
    check_values(value)
    return value
