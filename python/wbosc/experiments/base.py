"""The one interface every experiment has.

An experiment is an :class:`Experiment`: its name, variants, default duration, the world it runs
in, its own parameters, a function from an effective :class:`RunConfig` (which carries the seed)
to an :class:`Outcome` (log and metrics), its figures, and what counts as success. The CLI
(`wbosc run`, `wbosc config show`, `wbosc report`) and campaigns use only this interface.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

from .. import config as config_mod
from ..errors import InputError


@dataclasses.dataclass
class RunConfig:
    """Everything that decides a run: the same RunConfig gives the same metrics (up to timing)."""
    experiment: str
    variant: str | None = None
    robot: str | None = None            # a shipped robot's name or a description path (None: hume)
    seed: int = 0
    duration: float | None = None       # simulated seconds (None: the experiment's default)
    state: str | None = None            # estimator | truth (None: the experiment's default)
    goal: tuple | None = None           # walk only
    pushes: list = dataclasses.field(default_factory=list)
    world: dict = dataclasses.field(default_factory=dict)   # overrides of config/world.toml
    params: dict = dataclasses.field(default_factory=dict)  # overrides of the experiment's parameters


@dataclasses.dataclass
class Outcome:
    log: dict
    metrics: dict
    world_xml: str | None = None     # the world the run used (renders the video)
    world: dict | None = None        # its effective configuration (goes to config.toml)


@dataclasses.dataclass(frozen=True)
class Experiment:
    name: str
    summary: str
    simulate: Callable[[RunConfig, bool], Outcome]     # (effective config, quiet) -> Outcome
    figures: Callable[[dict, dict, object], None]      # (log, metrics, plots folder)
    # each of these takes (variant, robot); robot: a name, a description path or None (Hume)
    default_duration: Callable[..., float]
    world: Callable[..., dict]                         # effective world configuration of a variant
    parameters: Callable[..., dict]                    # effective experiment parameters of a variant
    variants: tuple = ()                               # the first is the default
    # default: it did not fall and did not give up (the robot's safe state, docs/world.md)
    success: Callable[[dict], bool] = lambda m: not m.get("fell", False) and not m.get("safe_state", False)
    accepts: frozenset = frozenset({"world", "pushes", "state", "params"})  # which RunConfig parts apply
    video: bool = True
    # the combinations this experiment cannot run (e.g. a terrain under its start feet): InputError,
    # before anything is simulated; given the resolved RunConfig
    check: Callable[[RunConfig], None] | None = None
    # the robots (description names) it runs on; None: every robot
    robots: tuple | None = None

    @property
    def default_variant(self) -> str | None:
        return self.variants[0] if self.variants else None

    def resolve(self, cfg: RunConfig) -> RunConfig:
        """Check a RunConfig against this experiment and fill in its defaults (InputError on bad input)."""
        cfg = dataclasses.replace(cfg, pushes=list(cfg.pushes), world=dict(cfg.world or {}), params=dict(cfg.params or {}))
        if self.variants:
            cfg.variant = cfg.variant or self.default_variant
            if cfg.variant not in self.variants:
                what = "world preset" if set(self.variants) == {"realistic", "ideal"} else f"{self.name} variant"
                raise InputError(f"unknown {what} '{cfg.variant}' (known: {', '.join(self.variants)})")
        elif cfg.variant is not None:
            raise InputError(f"the {self.name} experiment has no variants (got '{cfg.variant}')")
        from .. import robots

        info = robots.load(cfg.robot)  # an unknown robot or a bad description: InputError
        if self.robots is not None and info.name not in self.robots:
            raise InputError(f"the {self.name} experiment runs on {', '.join(self.robots)} only, not on '{info.name}'")
        if cfg.duration is None:
            cfg.duration = float(self.default_duration(cfg.variant, cfg.robot))
        if isinstance(cfg.duration, bool) or not isinstance(cfg.duration, (int, float)) or not (
                math.isfinite(cfg.duration) and cfg.duration > 0):
            raise InputError(f"--duration must be a positive number of seconds, got {cfg.duration}")
        cfg.duration = float(cfg.duration)
        if isinstance(cfg.seed, bool) or not isinstance(cfg.seed, int) or cfg.seed < 0:
            raise InputError(f"--seed must be a non-negative integer, got {cfg.seed!r}")
        if cfg.state not in (None, "estimator", "truth"):
            raise InputError(f"--state must be 'estimator' or 'truth', got {cfg.state!r}")
        for part, given in (("world", cfg.world), ("pushes", cfg.pushes), ("state", cfg.state),
                            ("params", cfg.params)):
            if given and part not in self.accepts:
                flag = {"world": "--set", "pushes": "--push", "state": "--state", "params": "--param"}[part]
                raise InputError(f"the {self.name} experiment takes no {flag}")
        if cfg.goal is not None and "goal" not in self.accepts:
            raise InputError(f"--goal applies to the walk experiment")
        if cfg.goal is not None and not (len(cfg.goal) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in cfg.goal)):
            raise InputError(f"--goal must be two finite numbers X Y (m), got {list(cfg.goal)}")
        if cfg.world:
            config_mod.merge(self.world(cfg.variant, cfg.robot), cfg.world)  # unknown keys / wrong types: InputError
        if cfg.params:
            config_mod.merge(self.parameters(cfg.variant, cfg.robot), cfg.params)
        if self.check is not None:
            self.check(cfg)
        return cfg

    def effective_terrain(self, cfg: RunConfig) -> dict:
        """The world's [terrain] a resolved RunConfig runs on (checked: InputError if impossible)."""
        from ..sim import terrain as terrain_mod

        w = self.world(cfg.variant, cfg.robot)
        t = config_mod.merge(w, cfg.world)["terrain"] if cfg.world else w["terrain"]
        terrain_mod.validate(t)
        return t

    def run_config_dict(self, cfg: RunConfig, world: dict | None) -> dict:
        """What config.toml records: `wbosc run --config` of it repeats the run."""
        out = {"experiment": self.name, "variant": cfg.variant, "robot": cfg.robot, "seed": cfg.seed, "duration": cfg.duration,
               "state": cfg.state, "goal": list(cfg.goal) if cfg.goal is not None else None,
               "pushes": list(cfg.pushes), "params": cfg.params or None, "world": world}
        return {k: v for k, v in out.items() if v is not None}
