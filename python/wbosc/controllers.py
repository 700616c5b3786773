"""Hume's WBOSC controllers with the paper's task sets (Sec. VI-A) and Table I gains.

Dual support: [CoM z, yaw, pitch, roll]; single support: [CoM z, pitch, roll, swing foot x, y, z].
Gains come from ``config/hume.toml``, so they can be changed without touching code.
"""
from __future__ import annotations

import pathlib
import tomllib

import numpy as np

from . import _core

CONFIG = pathlib.Path(__file__).resolve().parent / "config" / "hume.toml"
# orientation axes: 0 roll (x), 1 pitch (y), 2 yaw (z)
_AXIS = {"roll": 0, "pitch": 1, "yaw": 2}


def load_config(path: str | pathlib.Path | None = None) -> dict:
    with open(path or CONFIG, "rb") as f:
        return tomllib.load(f)


def _set_gains(task, names, table):
    task.kp = np.array([table[n]["kp"] for n in names])
    task.ki = np.array([table[n]["ki"] for n in names])
    task.kd = np.array([table[n]["kd"] for n in names])


def dual_support_controller(model, config: dict | None = None, options=None) -> _core.WboscController:
    cfg = (config or load_config())["gains"]["dual_support"]
    body = ["yaw", "pitch", "roll"]
    tasks = [_core.TaskSpec("com", "com", [2]), _core.TaskSpec("body", "orientation", [_AXIS[a] for a in body])]
    ctl = _core.WboscController(model, [_core.ContactSpec("lfoot"), _core.ContactSpec("rfoot")], tasks,
                                options or _core.WboscOptions())
    _set_gains(ctl.task("com"), ["com_z"], cfg)
    _set_gains(ctl.task("body"), body, cfg)
    return ctl


def single_support_controller(model, stance: str, config: dict | None = None, options=None) -> _core.WboscController:
    if stance not in ("left", "right"):
        raise ValueError(f"stance must be 'left' or 'right', got {stance!r}")
    cfg = (config or load_config())["gains"]["single_support"]
    stance_foot, swing_foot = ("lfoot", "rfoot") if stance == "left" else ("rfoot", "lfoot")
    body = ["pitch", "roll"]
    tasks = [_core.TaskSpec("com", "com", [2]), _core.TaskSpec("body", "orientation", [_AXIS[a] for a in body]),
             _core.TaskSpec("swing", "frame_position", [0, 1, 2], frame=swing_foot)]
    ctl = _core.WboscController(model, [_core.ContactSpec(stance_foot)], tasks, options or _core.WboscOptions())
    _set_gains(ctl.task("com"), ["com_z"], cfg)
    _set_gains(ctl.task("body"), body, cfg)
    _set_gains(ctl.task("swing"), ["foot_x", "foot_y", "foot_z"], cfg)
    return ctl
