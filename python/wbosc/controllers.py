"""A biped's whole-body controllers with the paper's task sets (Sec. VI-A) and its description's gains.

Dual support: [CoM z, yaw, pitch, roll]; single support: [CoM z, pitch, roll, swing foot x, y, z].
Gains and foot frames come from the robot description (python/wbosc/robots/NAME.toml, Table I's
for Hume), so they can be changed without touching code. `kind` selects the family: "wbosc" (WboscController,
`options` a WboscOptions) or "qp" (QpController, `options` a QpControllerOptions).
"""
from __future__ import annotations

import numpy as np

from . import _core, robots

# orientation axes: 0 roll (x), 1 pitch (y), 2 yaw (z)
_AXIS = {"roll": 0, "pitch": 1, "yaw": 2}


def _set_gains(task, names, table):
    task.kp = np.array([table[n]["kp"] for n in names])
    task.ki = np.array([table[n]["ki"] for n in names])
    task.kd = np.array([table[n]["kd"] for n in names])


def _make(kind, model, contacts, tasks, options):
    if kind == "wbosc":
        return _core.WboscController(model, contacts, tasks, options or _core.WboscOptions())
    if kind == "qp":
        return _core.QpController(model, contacts, tasks, options or _core.QpControllerOptions())
    raise ValueError(f"unknown controller {kind!r} (known: wbosc, qp)")


def dual_support_controller(model, robot=None, options=None, kind="wbosc"):
    """`robot`: a ModelInfo, name or description path (None: Hume), for its gains and foot frames."""
    info = robots.load(robot)
    cfg = info.description["gains"]["dual_support"]
    feet = info.metadata["foot_frames"]
    body = ["yaw", "pitch", "roll"]
    tasks = [_core.TaskSpec("com", "com", [2]), _core.TaskSpec("body", "orientation", [_AXIS[a] for a in body])]
    ctl = _make(kind, model, [_core.ContactSpec(feet["left"]), _core.ContactSpec(feet["right"])], tasks, options)
    _set_gains(ctl.task("com"), ["com_z"], cfg)
    _set_gains(ctl.task("body"), body, cfg)
    return ctl


def single_support_controller(model, stance: str, robot=None, options=None, kind="wbosc"):
    if stance not in ("left", "right"):
        raise ValueError(f"stance must be 'left' or 'right', got {stance!r}")
    info = robots.load(robot)
    cfg = info.description["gains"]["single_support"]
    feet = info.metadata["foot_frames"]
    stance_foot, swing_foot = (feet["left"], feet["right"]) if stance == "left" else (feet["right"], feet["left"])
    body = ["pitch", "roll"]
    tasks = [_core.TaskSpec("com", "com", [2]), _core.TaskSpec("body", "orientation", [_AXIS[a] for a in body]),
             _core.TaskSpec("swing", "frame_position", [0, 1, 2], frame=swing_foot)]
    ctl = _make(kind, model, [_core.ContactSpec(stance_foot)], tasks, options)
    _set_gains(ctl.task("com"), ["com_z"], cfg)
    _set_gains(ctl.task("body"), body, cfg)
    _set_gains(ctl.task("swing"), ["foot_x", "foot_y", "foot_z"], cfg)
    return ctl
