"""Configuration files shipped with the package, and merging/validating user overrides.

Every key of an override must exist in the defaults and have a compatible type; anything else is
an InputError naming the key, raised before a run starts.
"""
from __future__ import annotations

import copy
import math
import pathlib
import tomllib

from ..errors import InputError

CONFIG_DIR = pathlib.Path(__file__).resolve().parent


_PARSED: dict = {}  # name -> (the file's (mtime_ns, size), its parsed tables)


def load(name: str) -> dict:
    """A shipped configuration file's tables (a fresh copy the caller may change). Parsed once per
    process while the file is unchanged: a campaign worker's run read world.toml up to three
    times, 10 ms each (docs/benchmarks.md, campaign throughput)."""
    path = CONFIG_DIR / f"{name}.toml"
    st = path.stat()
    key = (st.st_mtime_ns, st.st_size)
    cached = _PARSED.get(name)
    if cached is None or cached[0] != key:
        with open(path, "rb") as f:
            cached = _PARSED[name] = (key, tomllib.load(f))
    return copy.deepcopy(cached[1])


def dumps(d: dict) -> str:
    """TOML text of a configuration dictionary (config.toml, configs/run-N.toml, campaign specs),
    written by tomli-w; tomllib reads it back to the same dictionary. TOML has no null, so a table
    entry that is None is left out; numpy numbers and arrays and tuples are written as plain numbers
    and arrays."""
    import tomli_w

    return tomli_w.dumps(_plain(d))


def _plain(x):
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items() if v is not None}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if hasattr(x, "tolist"):  # numpy scalars and arrays
        return _plain(x.tolist())
    return x


def _check_type(key: str, default, value):
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise InputError(f"config key '{key}' must be true or false, got {value!r}")
    elif isinstance(default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"config key '{key}' must be a number, got {value!r}")
        if not math.isfinite(value) or abs(value) > 1e12:
            raise InputError(f"config key '{key}' must be a finite number of sensible size, got {value!r}")
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise InputError(f"config key '{key}' must be a string, got {value!r}")
    elif isinstance(default, list):
        if not isinstance(value, list):
            raise InputError(f"config key '{key}' must be a list, got {value!r}")
        if default and len(value) != len(default) and not isinstance(default[0], dict):
            raise InputError(f"config key '{key}' must have {len(default)} entries, got {len(value)}")
        if default and isinstance(default[0], (int, float)) and not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise InputError(f"config key '{key}' must be a list of numbers")
        if any(isinstance(v, (int, float)) and not isinstance(v, bool) and not (math.isfinite(v) and abs(v) <= 1e12)
               for v in value):
            raise InputError(f"config key '{key}' must hold finite numbers of sensible size, got {value!r}")


def merge(defaults: dict, override: dict, prefix: str = "", open_keys: tuple = ()) -> dict:
    """defaults updated by override, recursively; unknown keys are errors (except under open_keys)."""
    out = copy.deepcopy(defaults)
    for key, value in override.items():
        full = f"{prefix}{key}"
        if key not in out:
            if full in open_keys or prefix.rstrip(".") in open_keys:
                out[key] = copy.deepcopy(value)
                continue
            known = ", ".join(sorted(out)) or "none"
            raise InputError(f"unknown config key '{full}' (known here: {known})")
        if isinstance(out[key], dict):
            if not isinstance(value, dict):
                raise InputError(f"config key '{full}' must be a table")
            out[key] = merge(out[key], value, full + ".", open_keys)
        else:
            _check_type(full, out[key], value)
            out[key] = copy.deepcopy(value)
    return out


def overlay(defaults: dict, extra: dict, prefix: str = "") -> dict:
    """defaults with a robot description's values on top: where defaults has the key, as merge()
    (type-checked); a key it lacks is added (a robot's own tables, such as its actuators)."""
    out = copy.deepcopy(defaults)
    for key, value in extra.items():
        full = f"{prefix}{key}"
        if key not in out:
            out[key] = copy.deepcopy(value)
        elif isinstance(out[key], dict):
            if not isinstance(value, dict):
                raise InputError(f"config key '{full}' must be a table")
            out[key] = overlay(out[key], value, full + ".")
        else:
            _check_type(full, out[key], value)
            out[key] = copy.deepcopy(value)
    return out


def parse_set(assignments: list[str]) -> dict:
    """['a.b=1', 'c=true'] -> {'a': {'b': 1}, 'c': True} (values parsed as TOML)."""
    out: dict = {}
    for item in assignments:
        if "=" not in item:
            raise InputError(f"--set expects key=value, got '{item}'")
        key, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw  # a bare word is a string
        node = out
        parts = key.strip().split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out
