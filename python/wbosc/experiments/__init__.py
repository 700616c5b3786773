"""Experiments: one module each, every one an :class:`~wbosc.experiments.base.Experiment`.

Adding an experiment is adding its module and one line to ``REGISTRY`` below; the CLI, reports
and campaigns find it there.
"""
from __future__ import annotations

import pathlib

from ..errors import InputError
from .base import Experiment, Outcome, RunConfig  # noqa: F401
from . import balance, drop, stand, wedge

REGISTRY: dict[str, Experiment] = {e.name: e for e in (
    drop.EXPERIMENT,
    stand.EXPERIMENT,
    wedge.EXPERIMENT,
    balance.BALANCE,
    balance.WALK,
    balance.TERRAIN_EXPERIMENT,
)}


def get(name: str) -> Experiment:
    if name not in REGISTRY:
        raise InputError(f"unknown experiment '{name}' (known: {', '.join(sorted(REGISTRY))})")
    return REGISTRY[name]


def world_for(experiment: str, variant: str | None = None, robot: str | None = None) -> dict:
    """The effective world configuration an experiment runs with (`wbosc config show`)."""
    exp = get(experiment)
    return exp.world(exp.resolve(RunConfig(experiment, variant=variant, robot=robot)).variant, robot)


def execute(cfg: RunConfig, quiet: bool = True) -> tuple[RunConfig, Outcome]:
    """Resolve and simulate one run: (the effective RunConfig, its Outcome). Writes nothing."""
    exp = get(cfg.experiment)
    cfg = exp.resolve(cfg)
    outcome = exp.simulate(cfg, quiet)
    m = outcome.metrics
    m.setdefault("experiment", exp.name)
    if cfg.variant is not None:
        m.setdefault("variant", cfg.variant)
    m.setdefault("seed", cfg.seed)
    from .. import robots

    m.setdefault("robot", robots.load(cfg.robot).name)
    m["success"] = bool(exp.success(m))
    return cfg, outcome


def write(out, cfg: RunConfig, outcome: Outcome, video: bool = True, quiet: bool = True) -> pathlib.Path:
    from ..report import write_run

    exp = get(cfg.experiment)
    return write_run(out, outcome.log, outcome.metrics, exp.run_config_dict(cfg, outcome.world),
                     outcome.world_xml, figures=exp.figures, experiment=exp.name,
                     video=video and exp.video, quiet=quiet)


def run(cfg: RunConfig, out, video: bool = True, quiet: bool = True) -> dict:
    """Simulate and write the run folder `out`; returns the metrics."""
    cfg, outcome = execute(cfg, quiet=quiet)
    write(out, cfg, outcome, video=video, quiet=quiet)
    return outcome.metrics
