"""wbosc: whole-body operational space control for point-foot robots with series elastic actuators.

The C++ core (``wbosc._core``) holds the robot-side software; this package adds the model
files, the experiments, reports and the ``wbosc`` command line.
"""
from __future__ import annotations

import os
import pathlib

# MuJoCo picks its GL backend when first imported: offscreen EGL (software Mesa here) unless the
# user chose one. Must precede every `import mujoco`.
os.environ.setdefault("MUJOCO_GL", "egl")

from ._core import RobotModel, Status, build_type, conventions, status_message  # noqa: F401
from .errors import InputError  # noqa: F401
from .models import ModelInfo, hume, load_model  # noqa: F401
from . import robots  # noqa: F401,E402

from .version import __version__  # noqa: F401  (pyproject.toml, through the package metadata)
PACKAGE_DIR = pathlib.Path(__file__).resolve().parent


def cmake_prefix() -> str:
    """CMAKE_PREFIX_PATH entry for ``find_package(wbosc)`` from a C++ project."""
    return str(PACKAGE_DIR)
