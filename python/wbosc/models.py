"""Robot model files shipped with the package, and loading a RobotModel from them."""
from __future__ import annotations

import dataclasses
import importlib.metadata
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
    # the robot description it came from (python/wbosc/robots/, docs/robots.md); {} for a bare URDF
    description: dict = dataclasses.field(default_factory=dict, compare=False)

    def table(self, name: str) -> dict:
        """A table of the robot description (a copy): its controller's ``gains``, ``timing``, ...,
        ``world`` (its overrides of config/world.toml) or ``experiments``; {} if it has none."""
        import copy

        return copy.deepcopy(self.description.get(name, {}))

    def led_pattern(self) -> list:
        """The motion-capture markers' positions in the base frame (m), in the mocap's order: the
        description's led_positions, or its LED frames' positions at the neutral configuration."""
        if "led_positions" in self.metadata:
            return [np.asarray(p, dtype=float) for p in self.metadata["led_positions"]]
        model = self.robot_model(tracked_frames=list(self.metadata["torso_leds"]))
        model.update(model.neutral_configuration(), np.zeros(model.nv))
        return [model.frame_position(n) for n in self.metadata["torso_leds"]]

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
            if key in self.metadata and self.metadata[key] not in frames:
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
    """Hume, from its robot description (python/wbosc/robots/hume.toml)."""
    from . import robots

    return robots.load("hume")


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
    """A shipped robot by name (``hume``, ``bolt``), a robot description (.toml) or any URDF file by path."""
    from . import robots

    if spec is None or spec in robots.shipped() or str(spec).lower().endswith(".toml"):
        return robots.load(spec)
    path = pathlib.Path(spec)
    if not path.exists():
        raise InputError(f"model '{spec}' is neither a shipped robot ({', '.join(robots.shipped())}) nor an existing file")
    if path.suffix.lower() != ".urdf":
        raise InputError(f"model file '{spec}' is not a URDF (expected a .urdf file)")
    try:
        ET.parse(path)
    except ET.ParseError as e:
        raise InputError(f"URDF file '{spec}' is malformed XML: {e}") from None
    return ModelInfo(path.stem, path, None, {})
