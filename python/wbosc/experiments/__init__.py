"""Experiments: one module per experiment (config -> run -> log -> metrics -> plots)."""
from __future__ import annotations

import functools
import types

from . import balance, drop, stand, wedge


def _mode(name):
    return types.SimpleNamespace(run=functools.partial(balance.run, mode=name))


EXPERIMENTS = {"drop": drop, "stand": stand, "wedge": wedge, "balance": balance,
               "walk": _mode("walk"), "terrain": _mode("terrain")}
