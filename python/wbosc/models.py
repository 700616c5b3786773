"""Robot model files shipped with the package, and loading a RobotModel from them."""
from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

from ._core import RobotModel
from .errors import InputError

MODELS_DIR = pathlib.Path(__file__).resolve().parent / "models"


@dataclasses.dataclass(frozen=True)
class ModelInfo:
    """Where a robot's files are, and what the URDF cannot carry (see models/hume/generate.py)."""

    name: str
    urdf: pathlib.Path
    mjcf: pathlib.Path | None
    metadata: dict

    @property
    def armature(self) -> np.ndarray:
        return np.asarray(self.metadata.get("armature", []), dtype=float)

    @property
    def foot_frames(self) -> dict:
        return dict(self.metadata.get("foot_frames", {}))

    def tracked_frames(self) -> list[str]:
        """What the controller needs every tick: the feet, the base and the IMU."""
        frames = list(self.foot_frames.values())
        for key in ("base_frame", "imu_frame"):
            if key in self.metadata:
                frames.append(self.metadata[key])
        return frames

    def robot_model(self, tracked_frames: list[str] | None = None, with_armature: bool = True,
                    strict: bool = False) -> RobotModel:
        """The RobotModel of this URDF. ``strict`` refuses physically impossible inertias (by
        default they load, with one warning line on stderr; docs/model.md)."""
        frames = self.tracked_frames() if tracked_frames is None else tracked_frames
        arm = self.armature if (with_armature and self.armature.size) else None
        return RobotModel(str(self.urdf), frames, arm, strict)


def example_robot_data_dir() -> pathlib.Path | None:
    """The robots/ folder of the installed ``example-robot-data`` wheel (the ``robots`` extra:
    ``pip install 'wbosc[robots]'``), or None if it is not installed. The wheel has no Python
    module: its files are under ``cmeel.prefix/share/example-robot-data/robots/`` of site-packages,
    one ``<name>_description/`` folder per robot (URDFs, SRDFs and meshes; the URDFs name their
    meshes as ``package://`` resources, which the RobotModel never opens)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    robots = pathlib.Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    return robots if robots.is_dir() else None


def hume() -> ModelInfo:
    d = MODELS_DIR / "hume"
    return ModelInfo("hume", d / "hume.urdf", d / "hume.xml", json.loads((d / "hume.json").read_text()))


# The scaling benchmark's point-foot robots (models/legged/generate.py): name -> (legs, joints per leg)
LEGGED = {"triped": (3, 3), "quadruped": (4, 3), "quadruped_k4": (4, 4), "quadruped_k5": (4, 5), "quadruped_k6": (4, 6)}


def legged(name: str) -> ModelInfo:
    """One of the scaling benchmark's test robots (LEGGED): feet foot_0 ... foot_<legs - 1>; no MuJoCo world."""
    if name not in LEGGED:
        raise InputError(f"unknown test robot '{name}' (known: {', '.join(LEGGED)})")
    legs, joints = LEGGED[name]
    return ModelInfo(name, MODELS_DIR / "legged" / f"{name}.urdf", None,
                     {"foot_frames": {f"foot_{i}": f"foot_{i}" for i in range(legs)}, "legs": legs,
                      "joints_per_leg": joints})


def load_model(spec: str | None = None) -> ModelInfo:
    """A shipped model by name (``hume``) or any URDF file by path."""
    if spec is None or spec == "hume":
        return hume()
    path = pathlib.Path(spec)
    if not path.exists():
        raise InputError(f"model '{spec}' is neither a shipped model (hume) nor an existing file")
    if path.suffix.lower() != ".urdf":
        raise InputError(f"model file '{spec}' is not a URDF (expected a .urdf file)")
    try:
        ET.parse(path)
    except ET.ParseError as e:
        raise InputError(f"URDF file '{spec}' is malformed XML: {e}") from None
    return ModelInfo(path.stem, path, None, {})
