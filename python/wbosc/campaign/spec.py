"""Campaign specifications (TOML): what to run, how often, and which factors to vary.

A spec names an experiment and variant, a base configuration (world ``--set``-style overrides and
experiment ``--param`` overrides), the number of runs, and factors. A factor sets one key per run,
either from a ``grid`` (the grids' Cartesian product is cycled through by run index) or from a
``distribution`` (uniform, normal, choice, integers). Run i's values depend only on the campaign
seed and i, so a campaign is reproducible and every run can be repeated alone
(docs/campaigns.md has the reference).
"""
from __future__ import annotations

import copy
import fnmatch
import hashlib
import json
import math
import pathlib

import numpy as np

from .. import config as config_mod
from ..errors import InputError

SPECS_DIR = pathlib.Path(__file__).resolve().parent / "specs"

CAMPAIGN_KEYS = {"name", "description", "experiment", "robot", "variant", "runs", "seed", "first_seed", "duration", "state",
                 "goal", "success", "pushes", "focus", "group"}
FACTOR_KEYS = {"key", "grid", "distribution", "low", "high", "mean", "std", "values", "weights", "scale"}
DISTRIBUTIONS = {"uniform", "normal", "choice", "integers"}
# run parameters a factor may set besides world keys ("a.b.c") and experiment parameters ("param.x")
PUSH_KEYS = {"push.impulse": 0.0, "push.direction_deg": 0.0, "push.start": 3.0, "push.duration": 0.1,
             "push.vertical_deg": 0.0}
RUN_KEYS = {"seed", "duration", "variant"}
RESERVED_COLUMNS = {"run", "seed", "status", "wall_time_s", "cpu_time_s", "error", "success"}
_CONDITION_OPS = ("<=", ">=", "==", "!=", "<", ">")


def builtin_specs() -> dict[str, pathlib.Path]:
    return {p.stem: p for p in sorted(SPECS_DIR.glob("*.toml"))}


def locate(name_or_path: str) -> pathlib.Path:
    """A built-in campaign's name or a spec file's path. A file wins over a built-in name; a folder
    does not (a campaign folder named after its spec, such as runs of `--out push-5` in the current
    folder, would otherwise hide the built-in)."""
    p = pathlib.Path(name_or_path)
    specs = builtin_specs()
    if p.suffix == ".toml" or p.is_file() or (p.exists() and name_or_path not in specs):
        return p
    if name_or_path in specs:
        return specs[name_or_path]
    raise InputError(f"no campaign spec '{name_or_path}': not a file, and not a built-in campaign "
                     f"(built-in: {', '.join(specs)})")


def load(name_or_path: str, overrides: dict | None = None, base: list | None = None,
         params: list | None = None) -> "Spec":
    """A spec from a built-in name or a file; `overrides` replace [campaign] keys, `base` and
    `params` (KEY=VALUE strings, as --set and --param take them) add to [base] and [params]."""
    from ..cli import load_toml

    path = locate(name_or_path)
    raw = copy.deepcopy(load_toml(path, "campaign spec"))
    if overrides:
        if not isinstance(raw.get("campaign", {}), dict):
            raise InputError("[campaign] must be a table")
        raw.setdefault("campaign", {}).update(overrides)
    for table, items in (("base", base), ("params", params)):
        if items:
            if not isinstance(raw.get(table, {}), dict):
                raise InputError(f"[{table}] must be a table of KEY = VALUE")
            tree = {}
            for k, v in _flatten(raw.get(table, {})).items():
                set_path(tree, k, v)
            for k, v in _flatten(config_mod.parse_set(items)).items():
                set_path(tree, k, v)
            raw[table] = tree
    return Spec.from_dict(raw, source=str(path))


def _num(name: str, key: str, v, positive=False, nonneg=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"factor '{name}': {key} must be a finite number, got {v!r}")
    if positive and not v > 0:
        raise InputError(f"factor '{name}': {key} must be positive, got {v}")
    if nonneg and v < 0:
        raise InputError(f"factor '{name}': {key} must be >= 0, got {v}")
    return float(v)


def _flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _split_index(key: str) -> tuple[str, int | None]:
    """'a.b[2]' -> ('a.b', 2); brackets holding anything but an integer are a glob ('k[pi]')."""
    if key.endswith("]") and "[" in key:
        base, idx = key[:-1].rsplit("[", 1)
        if idx.lstrip("-").isdigit():
            return base, int(idx)
    return key, None


def set_path(tree: dict, dotted: str, value) -> None:
    node = tree
    parts = dotted.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def get_path(tree: dict, dotted: str):
    node = tree
    for p in dotted.split("."):
        if not isinstance(node, dict) or p not in node:
            raise KeyError(dotted)
        node = node[p]
    return node


class Factor:
    def __init__(self, name: str, d: dict):
        if not isinstance(d, dict):
            raise InputError(f"factor '{name}' must be a table with a key and a grid or a distribution")
        unknown = set(d) - FACTOR_KEYS
        if unknown:
            raise InputError(f"factor '{name}': unknown field '{sorted(unknown)[0]}' (known: {', '.join(sorted(FACTOR_KEYS))})")
        if name in RESERVED_COLUMNS:
            raise InputError(f"factor name '{name}' is reserved for a results column ({', '.join(sorted(RESERVED_COLUMNS))})")
        self.name = name
        self.key = d.get("key", name)
        if not isinstance(self.key, str) or not self.key:
            raise InputError(f"factor '{name}': key must be a configuration key or run parameter")
        self.scale = d.get("scale", False)
        if not isinstance(self.scale, bool):
            raise InputError(f"factor '{name}': scale must be true or false")
        self.grid = d.get("grid")
        self.distribution = d.get("distribution")
        if (self.grid is None) == (self.distribution is None):
            raise InputError(f"factor '{name}' needs exactly one of grid = [...] or distribution = \"...\"")
        if self.grid is not None:
            if not isinstance(self.grid, list) or not self.grid:
                raise InputError(f"factor '{name}': grid must be a non-empty list of values")
            extra = set(d) - {"key", "grid", "scale"}
            if extra:
                raise InputError(f"factor '{name}': a grid takes no '{sorted(extra)[0]}'")
        else:
            self._check_distribution(d)

    def _check_distribution(self, d: dict) -> None:
        name, dist = self.name, self.distribution
        if dist not in DISTRIBUTIONS:
            raise InputError(f"factor '{name}': unknown distribution '{dist}' (known: {', '.join(sorted(DISTRIBUTIONS))})")
        allowed = {"uniform": {"low", "high"}, "integers": {"low", "high"}, "normal": {"mean", "std", "low", "high"},
                   "choice": {"values", "weights"}}[dist] | {"key", "distribution", "scale"}
        extra = set(d) - allowed
        if extra:
            raise InputError(f"factor '{name}': a {dist} distribution takes no '{sorted(extra)[0]}'")
        if dist in ("uniform", "integers"):
            for k in ("low", "high"):
                if k not in d:
                    raise InputError(f"factor '{name}': a {dist} distribution needs low and high")
            self.low, self.high = _num(name, "low", d["low"]), _num(name, "high", d["high"])
            if self.low > self.high:
                raise InputError(f"factor '{name}': low ({self.low}) is greater than high ({self.high})")
            if dist == "integers" and not (float(self.low).is_integer() and float(self.high).is_integer()):
                raise InputError(f"factor '{name}': integers needs integer low and high")
        elif dist == "normal":
            if "mean" not in d or "std" not in d:
                raise InputError(f"factor '{name}': a normal distribution needs mean and std")
            self.mean, self.std = _num(name, "mean", d["mean"]), _num(name, "std", d["std"], nonneg=True)
            self.low = _num(name, "low", d["low"]) if "low" in d else -math.inf
            self.high = _num(name, "high", d["high"]) if "high" in d else math.inf
            if self.low > self.high:
                raise InputError(f"factor '{name}': low ({self.low}) is greater than high ({self.high})")
            if not self.low <= self.mean <= self.high:
                raise InputError(f"factor '{name}': the mean {self.mean} lies outside [low, high]")
        else:
            values = d.get("values")
            if not isinstance(values, list) or not values:
                raise InputError(f"factor '{name}': choice needs a non-empty list of values")
            self.values = values
            w = d.get("weights")
            if w is not None:
                if not isinstance(w, list) or len(w) != len(values):
                    raise InputError(f"factor '{name}': weights must be a list with one weight per value")
                w = [_num(name, "weights", x, nonneg=True) for x in w]
                if sum(w) <= 0:
                    raise InputError(f"factor '{name}': the weights sum to zero")
                self.weights = np.asarray(w) / sum(w)
            else:
                self.weights = None

    def draw(self, rng: np.random.Generator):
        dist = self.distribution
        if dist == "uniform":
            return float(rng.uniform(self.low, self.high))
        if dist == "integers":
            return int(rng.integers(int(self.low), int(self.high), endpoint=True))
        if dist == "normal":
            for _ in range(1000):  # truncated normal by rejection within [low, high]
                x = float(rng.normal(self.mean, self.std))
                if self.low <= x <= self.high:
                    return x
            return float(min(max(self.mean, self.low), self.high))
        i = int(rng.choice(len(self.values), p=self.weights))
        return self.values[i]

    def extremes(self) -> list:
        """Values a run can take at the edges (checked against the configuration at load)."""
        if self.grid is not None:
            return list(self.grid)
        if self.distribution == "choice":
            return list(self.values)
        lo = self.low if math.isfinite(self.low) else self.mean - 6 * self.std
        hi = self.high if math.isfinite(self.high) else self.mean + 6 * self.std
        return [int(lo), int(hi)] if self.distribution == "integers" else [lo, hi]

    def to_dict(self) -> dict:
        d = {"key": self.key}
        if self.scale:
            d["scale"] = True
        if self.grid is not None:
            d["grid"] = self.grid
            return d
        d["distribution"] = self.distribution
        if self.distribution in ("uniform", "integers"):
            d.update(low=self.low, high=self.high)
        elif self.distribution == "normal":
            d.update(mean=self.mean, std=self.std)
            if math.isfinite(self.low):
                d["low"] = self.low
            if math.isfinite(self.high):
                d["high"] = self.high
        else:
            d["values"] = self.values
            if self.weights is not None:
                d["weights"] = [float(w) for w in self.weights]
        return d


def parse_condition(text: str):
    """'fell', 'not fell', 'max_orientation_error_rad <= 0.04' -> (metric, op, value)."""
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"a success condition must be a string like 'not fell' or 'metric <= 0.04', got {text!r}")
    t = text.strip()
    for op in _CONDITION_OPS:
        if op in t:
            metric, value = (x.strip() for x in t.split(op, 1))
            try:
                v = float(value)
            except ValueError:
                if value in ("true", "false"):
                    v = value == "true"
                else:
                    raise InputError(f"success condition '{text}': '{value}' is not a number") from None
            if not metric.isidentifier():
                raise InputError(f"success condition '{text}': '{metric}' is not a metric name")
            return metric, op, v
    if t.startswith("not "):
        metric = t[4:].strip()
        if metric.isidentifier():
            return metric, "==", False
    if t.isidentifier():
        return t, "==", True
    raise InputError(f"success condition '{text}' is not understood (write 'metric', 'not metric' or 'metric OP number')")


def check_condition(metrics: dict, cond) -> bool:
    metric, op, v = cond
    x = metrics.get(metric)
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return False
    x = bool(x) if isinstance(v, bool) else x
    return {"<=": x <= v, ">=": x >= v, "==": x == v, "!=": x != v, "<": x < v, ">": x > v}[op]


class Spec:
    """A validated campaign specification."""

    def __init__(self):
        self.source = None

    @classmethod
    def from_dict(cls, raw: dict, source: str | None = None) -> "Spec":
        from .. import experiments

        s = cls()
        s.source = source
        unknown = set(raw) - {"campaign", "base", "params", "factors"}
        if unknown:
            raise InputError(f"unknown campaign spec table '{sorted(unknown)[0]}' (known: campaign, base, params, factors)")
        c = raw.get("campaign")
        if not isinstance(c, dict):
            raise InputError("a campaign spec needs a [campaign] table with at least experiment and runs")
        unknown = set(c) - CAMPAIGN_KEYS
        if unknown:
            raise InputError(f"unknown key '{sorted(unknown)[0]}' in [campaign] (known: {', '.join(sorted(CAMPAIGN_KEYS))})")
        if "experiment" not in c:
            raise InputError("[campaign] needs experiment = \"NAME\"")
        s.experiment = experiments.get(c["experiment"]) if isinstance(c["experiment"], str) else None
        if s.experiment is None:
            raise InputError("[campaign] experiment must be a name")
        s.name = c.get("name", pathlib.Path(source).stem if source else "campaign")
        s.description = c.get("description", "")
        s.runs = c.get("runs")
        if isinstance(s.runs, bool) or not isinstance(s.runs, int) or s.runs < 1:
            raise InputError(f"[campaign] runs must be a positive integer, got {s.runs!r}")
        s.seed = c.get("seed", 0)
        s.first_seed = c.get("first_seed", 0)
        for k in ("seed", "first_seed"):
            v = getattr(s, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise InputError(f"[campaign] {k} must be a non-negative integer, got {v!r}")
        s.variant, s.duration, s.state = c.get("variant"), c.get("duration"), c.get("state")
        s.robot = c.get("robot")
        if s.robot is not None and not isinstance(s.robot, str):
            raise InputError(f"[campaign] robot must be a robot's name or description path, got {s.robot!r}")
        s.duration_given = s.duration is not None
        s.focus = c.get("focus", [])
        s.group = c.get("group")
        if isinstance(s.focus, str):
            s.focus = [s.focus]
        if not isinstance(s.focus, list) or not all(isinstance(x, str) for x in s.focus):
            raise InputError("[campaign] focus must be a list of metric names")
        s.goal = c.get("goal")
        if s.goal is not None and not (isinstance(s.goal, list) and len(s.goal) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in s.goal)):
            raise InputError(f"[campaign] goal must be two finite numbers [X, Y] (m), got {s.goal!r}")
        s.pushes = c.get("pushes", [])
        if not isinstance(s.pushes, list):
            raise InputError("[campaign] pushes must be a list of {start, duration, force} tables")
        success = c.get("success")
        if success is None:
            s.success = None
        else:
            s.success = [success] if isinstance(success, str) else success
            if not isinstance(s.success, list) or not s.success:
                raise InputError("[campaign] success must be a condition or a non-empty list of conditions")
            s.conditions = [parse_condition(x) for x in s.success]
        base = raw.get("base", {})
        params = raw.get("params", {})
        for name, t in (("base", base), ("params", params)):
            if not isinstance(t, dict):
                raise InputError(f"[{name}] must be a table of KEY = VALUE")
        # flat dotted keys or nested tables, as --set takes them
        s.base = {}
        for k, v in _flatten(base).items():
            set_path(s.base, k, v)
        s.params = {}
        for k, v in _flatten(params).items():
            set_path(s.params, k, v)
        factors = raw.get("factors", {})
        if not isinstance(factors, dict):
            raise InputError("[factors] must hold one table per factor ([factors.NAME])")
        s.factors = [Factor(n, d) for n, d in factors.items()]
        s._validate()
        return s

    # -- validation against the experiment's configuration ------------------------------------
    def _validate(self) -> None:
        from ..experiments import RunConfig
        from ..sim import world as world_mod

        exp = self.experiment
        base = exp.resolve(RunConfig(exp.name, variant=self.variant, robot=self.robot, duration=self.duration, state=self.state,
                                     goal=tuple(self.goal) if self.goal else None, pushes=self.pushes,
                                     world=self.base, params=self.params))
        self.variant = base.variant
        if "goal" in exp.accepts and self.goal is None:
            raise InputError(f"the {exp.name} experiment needs [campaign] goal = [X, Y] (m)")
        self.duration = base.duration if self.duration_given or not any(
            f.key == "variant" for f in self.factors) else None
        if self.group is not None and self.group not in [f.name for f in self.factors]:
            raise InputError(f"[campaign] group must name a factor, got {self.group!r}")
        w0 = exp.world(self.variant, self.robot)
        world = config_mod.merge(w0, self.base) if w0 else {}
        flat_world = _flatten(world)
        params = config_mod.merge(exp.parameters(self.variant, self.robot), self.params)
        for f in self.factors:
            key, idx = _split_index(f.key)
            if key in PUSH_KEYS or key in RUN_KEYS:
                if idx is not None or f.scale:
                    raise InputError(f"factor '{f.name}': {key} takes neither an index nor scale")
                if key.startswith("push.") and "pushes" not in exp.accepts:
                    raise InputError(f"factor '{f.name}': the {exp.name} experiment takes no pushes")
                bad = [v for v in f.extremes() if (key != "variant") and not (
                    isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v))]
                if bad:
                    raise InputError(f"factor '{f.name}': {key} takes finite numbers, got {bad[0]!r}")
                if key == "push.impulse" and min(f.extremes()) < 0:
                    raise InputError(f"factor '{f.name}': push.impulse must be >= 0 (N s), got {min(f.extremes())}")
                continue
            if key.startswith("param."):
                pkey = key[len("param."):]
                if pkey not in params:
                    raise InputError(f"factor '{f.name}': unknown experiment parameter '{pkey}' of {exp.name} "
                                     f"(known: {', '.join(sorted(params))})")
                matches = [pkey]
                tree = params
            else:
                if not world:
                    raise InputError(f"factor '{f.name}': the {exp.name} experiment has no world configuration")
                matches = [k for k in flat_world if fnmatch.fnmatchcase(k, key)]
                if not matches:
                    raise InputError(f"factor '{f.name}': unknown configuration key '{key}' "
                                     f"(a world key such as latency.link_delay, param.NAME, seed, duration or push.*)")
                if len(matches) > 1 and not f.scale:
                    raise InputError(f"factor '{f.name}': the pattern '{key}' matches {len(matches)} keys; "
                                     "a pattern needs scale = true")
                tree = world
            for m in matches:
                current = get_path(tree, m)
                if idx is not None and not (isinstance(current, list) and -len(current) <= idx < len(current)):
                    raise InputError(f"factor '{f.name}': '{m}' has no entry [{idx}]")
                if f.scale and not _numeric_leaf(current):
                    raise InputError(f"factor '{f.name}': scale = true needs numbers at '{m}'")
        # every factor's extreme values must make a valid run (one factor at a time)
        base_values = self.values(0)
        for f in self.factors:
            for v in f.extremes():
                values = dict(base_values, **{f.name: v})
                cfg = self.run_config(0, values)
                try:
                    cfg = exp.resolve(cfg)
                    if cfg.world or exp.world(cfg.variant, cfg.robot):
                        world_mod.validate_world_config(config_mod.merge(exp.world(cfg.variant, cfg.robot), cfg.world))
                    if cfg.pushes:
                        world_mod.validate_pushes(cfg.pushes)
                except InputError as e:
                    raise InputError(f"factor '{f.name}' = {v!r} gives an invalid run: {e}") from None

    # -- runs ------------------------------------------------------------------------------------
    def grid_cells(self) -> int:
        return int(np.prod([len(f.grid) for f in self.factors if f.grid is not None])) if self.factors else 1

    def values(self, index: int) -> dict:
        """The factors' values of run `index`: from the campaign seed and the index only."""
        grids = [f for f in self.factors if f.grid is not None]
        cell = {}
        if grids:
            sizes = [len(f.grid) for f in grids]
            k = index % int(np.prod(sizes))
            for f, n in zip(reversed(grids), reversed(sizes)):
                cell[f.name] = f.grid[k % n]
                k //= n
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, index]))
        out = {}
        for f in self.factors:
            out[f.name] = cell[f.name] if f.grid is not None else f.draw(rng)
        return out

    def run_config(self, index: int, values: dict | None = None):
        """The RunConfig of run `index` (values: the factors' values, default drawn for `index`)."""
        from ..experiments import RunConfig

        values = self.values(index) if values is None else values
        exp = self.experiment
        world = copy.deepcopy(self.base)
        params = copy.deepcopy(self.params)
        run = {"seed": self.first_seed + index, "duration": self.duration, "variant": self.variant}
        for f in self.factors:
            if f.key == "variant":
                run["variant"] = values[f.name]
        push = dict(PUSH_KEYS)
        has_push = False
        eff_world = None
        for f in self.factors:
            v = values[f.name]
            key, idx = _split_index(f.key)
            if key in RUN_KEYS:
                run[key] = v
                continue
            if key in PUSH_KEYS:
                push[key] = v
                has_push = True
            else:
                if key.startswith("param."):
                    tree_defaults = config_mod.merge(exp.parameters(run["variant"], self.robot), params)
                    target, matches = params, [key[len("param."):]]
                else:
                    if eff_world is None:
                        eff_world = _flatten(config_mod.merge(exp.world(run["variant"], self.robot), self.base))
                    tree_defaults = None
                    target = world
                    matches = [k for k in eff_world if fnmatch.fnmatchcase(k, key)]
                for m in matches:
                    current = get_path(tree_defaults, m) if tree_defaults is not None else eff_world[m]
                    set_path(target, m, _apply(current, v, idx, f.scale))
        pushes = list(self.pushes)
        if has_push:
            pushes.append(push_from(push))
        return RunConfig(exp.name, variant=run["variant"], robot=self.robot, seed=int(run["seed"]), duration=run["duration"],
                         state=self.state, goal=tuple(self.goal) if self.goal else None, pushes=pushes,
                         world=world, params=params)

    def success_of(self, metrics: dict) -> bool:
        if self.success is None:
            return bool(metrics.get("success"))
        return all(check_condition(metrics, c) for c in self.conditions)

    # -- identity and printing -------------------------------------------------------------------
    def to_dict(self) -> dict:
        c = {"name": self.name, "description": self.description, "experiment": self.experiment.name,
             "robot": self.robot, "variant": self.variant, "runs": self.runs, "seed": self.seed, "first_seed": self.first_seed,
             "duration": self.duration, "state": self.state, "goal": self.goal, "pushes": self.pushes or None,
             "success": self.success, "focus": self.focus or None, "group": self.group}
        out = {"campaign": {k: v for k, v in c.items() if v is not None and v != ""}}
        if self.base:
            out["base"] = self.base
        if self.params:
            out["params"] = self.params
        if self.factors:
            out["factors"] = {f.name: f.to_dict() for f in self.factors}
        return out

    def identity(self) -> str:
        """What a campaign folder must match to be continued: everything but the number of runs
        (raising `runs` extends a campaign: run i's values do not depend on it)."""
        d = self.to_dict()
        d["campaign"] = {k: v for k, v in d["campaign"].items() if k not in ("runs", "description")}
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]

    def dumps(self) -> str:
        from ..config import dumps

        return dumps(self.to_dict())


def _numeric_leaf(x) -> bool:
    if isinstance(x, bool):
        return False
    if isinstance(x, (int, float)):
        return True
    return isinstance(x, list) and bool(x) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in x)


def _apply(current, value, idx, scale):
    if idx is not None:
        out = list(current)
        out[idx] = out[idx] * value if scale else value
        return out
    if scale:
        if isinstance(current, list):
            return [x * value for x in current]
        return current * value
    if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def push_from(p: dict) -> dict:
    """A push on the torso from impulse (N s), horizontal direction (deg, 0 = +x forward, 90 = +y
    left), elevation (deg, positive up), start and duration (s)."""
    d, e = math.radians(p["push.direction_deg"]), math.radians(p["push.vertical_deg"])
    f = p["push.impulse"] / p["push.duration"] if p["push.duration"] > 0 else math.inf
    force = [f * math.cos(e) * math.cos(d), f * math.cos(e) * math.sin(d), f * math.sin(e)]
    return {"start": float(p["push.start"]), "duration": float(p["push.duration"]), "force": force}
