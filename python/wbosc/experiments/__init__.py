"""Experiments: one module per experiment (config -> run -> log -> metrics -> plots)."""
from __future__ import annotations

import functools
import types

from . import balance, drop, stand, wedge


def _mode(name):
    return types.SimpleNamespace(run=functools.partial(balance.run, mode=name))


EXPERIMENTS = {"drop": drop, "stand": stand, "wedge": wedge, "balance": balance,
               "walk": _mode("walk"), "terrain": _mode("terrain")}


def world_for(experiment: str, variant: str | None = None) -> dict:
    """The effective world configuration an experiment runs with (`wbosc config show`)."""
    from .. import config as config_mod
    from ..errors import InputError
    from ..sim import world as world_mod

    if experiment not in EXPERIMENTS:
        raise InputError(f"unknown experiment '{experiment}' (known: {', '.join(sorted(EXPERIMENTS))})")
    cfg = world_mod.default_world_config()
    if experiment in ("stand", "wedge"):
        cfg = config_mod.merge(cfg, {"planarizer": {"enabled": True}})
    if experiment == "wedge":
        v = wedge.VARIANTS.get(variant or "hold")
        if v is None:
            raise InputError(f"unknown wedge variant '{variant}'")
        cfg = config_mod.merge(cfg, {"terrain": {"type": "wedges", "wedge_angle_deg": v["angle"]}})
    if experiment in ("balance", "walk", "terrain"):
        if (variant or "realistic") == "ideal":
            cfg = config_mod.merge(cfg, balance.IDEAL_WORLD)
        if experiment == "terrain":
            cfg = config_mod.merge(cfg, {"terrain": balance.terrain_params()["world_terrain"]})
    return cfg
