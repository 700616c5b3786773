"""Experiments: one module per experiment (config -> run -> log -> metrics -> plots)."""
from __future__ import annotations

from . import balance, drop, stand, wedge

EXPERIMENTS = {"drop": drop, "stand": stand, "wedge": wedge, "balance": balance}
