"""Run folders: written into a temporary sibling and renamed at the end, so that a failed or
interrupted run never leaves a half-written folder behind."""
from __future__ import annotations

import contextlib
import json
import pathlib
import shutil
import tempfile

import numpy as np


@contextlib.contextmanager
def run_folder(out: str | pathlib.Path):
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)


def write_metrics(folder: pathlib.Path, metrics: dict) -> None:
    def clean(x):
        if isinstance(x, (np.floating, np.integer)):
            return x.item()
        if isinstance(x, np.bool_):
            return bool(x)
        return x

    (folder / "metrics.json").write_text(json.dumps({k: clean(v) for k, v in metrics.items()}, indent=2) + "\n")
