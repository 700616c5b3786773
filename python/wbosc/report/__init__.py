"""Run folders as a researcher expects them: log, metrics, config.toml, plots, video, index.html.

`write_run` is called by every experiment; `regenerate` (``wbosc report DIR``) remakes the plots
and the page from a folder's log alone.
"""
from __future__ import annotations

import json
import pathlib

import numpy as np

from ..rundir import run_folder, write_metrics
from . import figures, html, tomlw


def write_run(out, experiment: str, log: dict, metrics: dict, config: dict, world_xml: str | None,
              video: bool = True, quiet: bool = True) -> pathlib.Path:
    out = pathlib.Path(out)
    with run_folder(out) as tmp:
        np.savez_compressed(tmp / "log.npz", **log)
        write_metrics(tmp, metrics)
        (tmp / "config.toml").write_text(tomlw.dumps(config))
        if world_xml:
            (tmp / "world.xml").write_text(world_xml)
        make_plots(tmp, experiment, log, metrics)
        if video and world_xml and "qpos" in log:
            from . import video as video_mod

            video_mod.render(world_xml, log, tmp / "video.mp4", quiet=quiet)
        html.write_index(tmp, experiment, metrics)
    return out


def make_plots(folder: pathlib.Path, experiment: str, log: dict, metrics: dict) -> list[pathlib.Path]:
    plots = folder / "plots"
    plots.mkdir(exist_ok=True)
    return figures.plot_experiment(experiment, log, metrics, plots)


def regenerate(folder) -> list[pathlib.Path]:
    """Plots and index.html from log.npz + metrics.json (the log alone decides the figures' data)."""
    folder = pathlib.Path(folder)
    for name in ("log.npz", "metrics.json"):
        if not (folder / name).exists():
            from ..errors import InputError

            raise InputError(f"'{folder}' is not a run folder: {name} is missing")
    log = dict(np.load(folder / "log.npz"))
    metrics = json.loads((folder / "metrics.json").read_text())
    experiment = metrics.get("experiment", "unknown")
    paths = make_plots(folder, experiment, log, metrics)
    html.write_index(folder, experiment, metrics)
    return paths
