"""Robot descriptions: one TOML file per robot (docs/robots.md).

A description says where the robot's URDF comes from (a file of this package, of an installed
package such as example-robot-data, or a path), which frames are its feet, base, IMU and
motion-capture markers, its actuators, its start pose, and the controller's and the experiments'
values for it. ``load("hume")`` or ``load("path/to/robot.toml")`` gives its :class:`ModelInfo`;
everything above the C++ API reads the robot from there.

Shipped descriptions live beside this file (``hume.toml``, ``bolt.toml``).
"""
from __future__ import annotations

import copy
import importlib.metadata
import math
import pathlib
import tomllib

from ..errors import InputError
from ..models import ModelInfo

ROBOTS_DIR = pathlib.Path(__file__).resolve().parent
PACKAGE_DIR = ROBOTS_DIR.parent
DEFAULT = "hume"

# the tables a description may have (anything else is refused by name); the controller's tables
# mirror the C++ option groups (experiments/balance.py, ROBOT_TABLES)
TOP_KEYS = {"name", "summary", "source", "model", "feet", "actuators", "world", "experiments", "gains", "estimator",
            "timing", "planner", "replanning", "foot_choice", "dcm", "swing", "terrain_perception", "fault_monitor",
            "qp"}
MODEL_KEYS = {"urdf", "mjcf", "joints", "base_frame", "imu_frame", "imu_position", "leds", "led_positions",
              "armature", "effort_limit", "crouched_pose"}
FEET_KEYS = {"left", "right", "radius"}
ACTUATOR_TYPES = ("sea", "direct")
# where a package's files are: "<distribution>:<path>" -> that distribution's data folder
_PACKAGE_ROOTS = {"wbosc": lambda: PACKAGE_DIR,
                  "example-robot-data": lambda: _distribution_root("example-robot-data",
                                                                   "cmeel.prefix/share/example-robot-data")}
INSTALL_HINT = {"example-robot-data": "pip install 'wbosc[robots]' (example-robot-data, about 130 MB)"}


def _distribution_root(dist: str, sub: str) -> pathlib.Path | None:
    try:
        d = importlib.metadata.distribution(dist)
    except importlib.metadata.PackageNotFoundError:
        return None
    root = pathlib.Path(d.locate_file(sub))
    return root if root.is_dir() else None


def shipped() -> list[str]:
    """The names of the descriptions shipped with the package."""
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.toml"))


def resolve_file(ref: str, base: pathlib.Path, what: str) -> pathlib.Path:
    """A description's file reference: ``wbosc:PATH`` (this package), ``example-robot-data:PATH``
    (an installed package's data), or a path (relative to the description's folder)."""
    if not isinstance(ref, str) or not ref:
        raise InputError(f"{what} must be a file reference (a path, or 'package:path'), got {ref!r}")
    pkg, sep, rest = ref.partition(":")
    if sep and pkg in _PACKAGE_ROOTS:
        root = _PACKAGE_ROOTS[pkg]()
        if root is None:
            raise InputError(f"{what} '{ref}' needs the package {pkg}, which is not installed: {INSTALL_HINT.get(pkg, 'pip install ' + pkg)}")
        path = root / rest
    elif sep and len(pkg) > 1 and not pathlib.Path(ref).exists():
        raise InputError(f"{what} '{ref}': unknown package '{pkg}' (known: {', '.join(_PACKAGE_ROOTS)})")
    else:
        path = pathlib.Path(ref)
        path = path if path.is_absolute() else base / path
    if not path.is_file():
        raise InputError(f"{what} '{ref}' does not exist ({path})")
    return path


def load_description_text(spec) -> dict:
    """A description's parsed TOML without loading its model (listing robots whose packages may be
    missing)."""
    path = description_path(spec)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"robot description '{path}' is not valid TOML: {e}") from None


_CACHE: dict = {}  # (path, mtime_ns, size) -> ModelInfo


def description_path(spec) -> pathlib.Path:
    """A robot's description file: a shipped name (``hume``) or a path to a .toml file."""
    spec = str(spec) if spec else DEFAULT
    if (ROBOTS_DIR / f"{spec}.toml").is_file() and "/" not in spec:
        return ROBOTS_DIR / f"{spec}.toml"
    path = pathlib.Path(spec)
    if path.suffix.lower() == ".toml" and path.is_file():
        return path.resolve()
    raise InputError(f"robot '{spec}' is neither a shipped robot ({', '.join(shipped())}) nor a description file (.toml)")


def load(spec=None) -> ModelInfo:
    """The robot of a description (name or path; a ModelInfo is returned as it is), checked
    (InputError naming what is wrong)."""
    if isinstance(spec, ModelInfo):
        return spec
    path = description_path(spec)
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    if key not in _CACHE:
        try:
            with open(path, "rb") as f:
                d = tomllib.load(f)
        except tomllib.TOMLDecodeError as e:
            raise InputError(f"robot description '{path}' is not valid TOML: {e}") from None
        _CACHE[key] = from_description(d, path)
    return _CACHE[key]


def _numbers(d: dict, key: str, where: str, n: int | None = None, positive: bool = False) -> list[float]:
    v = d.get(key)
    if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise InputError(f"{where}.{key} must be a list of numbers, got {v!r}")
    if n is not None and len(v) != n:
        raise InputError(f"{where}.{key} needs one value per joint ({n}), got {len(v)}")
    if not all(math.isfinite(x) for x in v) or (positive and not all(x > 0 for x in v)):
        raise InputError(f"{where}.{key} must hold finite{' positive' if positive else ''} numbers, got {v}")
    return [float(x) for x in v]


def _point(p) -> bool:
    return isinstance(p, list) and len(p) == 3 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in p)


def _check_controller(d: dict, where: str) -> None:
    """The tables the walker and the planner's operating point read: [timing]'s phases (positive
    seconds) and [planner]'s kappa and t_prime pairs (x, y) and dual_time (>= 0 s)."""
    for table in ("timing", "planner"):
        if not isinstance(d.get(table), dict):
            raise InputError(f"{where} needs a [{table}] table")
    for key in ("transition", "lifting", "landing", "dual_support"):
        v = d["timing"].get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and 0 < v < 5):
            raise InputError(f"{where} [timing] {key} must be a duration in (0, 5) s, got {v!r}")
    for key in ("kappa", "t_prime"):
        v = d["planner"].get(key)
        if not (isinstance(v, list) and len(v) == 2 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
            raise InputError(f"{where} [planner] {key} must be two numbers [x, y], got {v!r}")
    v = d["planner"].get("dual_time", 0.0)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
        raise InputError(f"{where} [planner] dual_time must be a duration >= 0 s, got {v!r}")


def _unknown(d: dict, known: set, where: str) -> None:
    extra = sorted(set(d) - known)
    if extra:
        raise InputError(f"{where}: unknown key '{extra[0]}' (known: {', '.join(sorted(known))})")


def from_description(d: dict, path: pathlib.Path) -> ModelInfo:
    where = f"robot description '{path.name}'"
    _unknown(d, TOP_KEYS, where)
    for table in ("model", "feet"):
        if not isinstance(d.get(table), dict):
            raise InputError(f"{where} needs a [{table}] table")
    m, feet = d["model"], d["feet"]
    _unknown(m, MODEL_KEYS, f"{where} [model]")
    _unknown(feet, FEET_KEYS, f"{where} [feet]")
    name = d.get("name")
    if not isinstance(name, str) or not name:
        raise InputError(f"{where} needs name = \"...\"")
    urdf = resolve_file(m.get("urdf"), path.parent, f"{where} [model] urdf")
    mjcf = resolve_file(m["mjcf"], path.parent, f"{where} [model] mjcf") if "mjcf" in m else None
    joints = m.get("joints")
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise InputError(f"{where} [model] joints must list the actuated joints' names")
    n = len(joints)
    for key in ("base_frame", "imu_frame"):
        if not isinstance(m.get(key), str):
            raise InputError(f"{where} [model] needs {key} = \"FRAME\"")
    for key in ("left", "right"):
        if not isinstance(feet.get(key), str):
            raise InputError(f"{where} [feet] needs {key} = \"FRAME\" (the foot point's frame)")
    radius = feet.get("radius")
    if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not (math.isfinite(radius) and 0 < radius < 0.2):
        raise InputError(f"{where} [feet] radius must be a contact sphere radius in (0, 0.2) m, got {radius!r}")
    if feet["left"] == feet["right"]:
        raise InputError(f"{where} [feet] left and right must be two frames, both are '{feet['left']}'")
    if ("leds" in m) == ("led_positions" in m):
        raise InputError(f"{where} [model] needs exactly one of leds (URDF frames) and led_positions (m, base frame)")
    if "imu_position" in m and not _point(m["imu_position"]):
        raise InputError(f"{where} [model] imu_position must be a point [x, y, z] (m, base frame), got {m['imu_position']!r}")
    actuators = d.get("actuators", {})
    if not isinstance(actuators, dict):
        raise InputError(f"{where} [actuators] must be a table with type = \"sea\" or \"direct\"")
    _check_controller(d, where)
    if actuators.get("type") not in ACTUATOR_TYPES:
        raise InputError(f"{where} [actuators] type must be one of {', '.join(ACTUATOR_TYPES)}, got {actuators.get('type')!r}")
    meta = {
        "name": name,
        "description_file": str(path),
        "actuated_joints": list(joints),
        "armature": _numbers(m, "armature", f"{where} [model]", n) if "armature" in m else [0.0] * n,
        "effort_limit": _numbers(m, "effort_limit", f"{where} [model]", n, positive=True),
        "crouched_pose": _numbers(m, "crouched_pose", f"{where} [model]", n),
        "foot_frames": {"left": feet["left"], "right": feet["right"]},
        "base_frame": m["base_frame"],
        "imu_frame": m["imu_frame"],
        "foot_sphere_radius": float(radius),
    }
    if "leds" in m:
        if not isinstance(m["leds"], list) or not all(isinstance(x, str) for x in m["leds"]) or len(m["leds"]) < 3:
            raise InputError(f"{where} [model] leds must name at least 3 URDF frames")
        meta["torso_leds"] = list(m["leds"])
    else:
        leds = m["led_positions"]
        if not (isinstance(leds, list) and len(leds) >= 3 and all(_point(p) for p in leds)):
            raise InputError(f"{where} [model] led_positions must be at least 3 points [x, y, z] (m, base frame)")
        meta["led_positions"] = [[float(x) for x in p] for p in leds]
        meta["torso_leds"] = [f"led_{i}" for i in range(len(leds))]  # the world's marker sites
    info = ModelInfo(name, urdf, mjcf, meta, copy.deepcopy(d))
    _check_model(info, where)
    return info


def _check_model(info: ModelInfo, where: str) -> None:
    """The description against its URDF: joints in the model's order, frames that exist."""
    model = info.robot_model(tracked_frames=[])
    names = list(model.actuated_joint_names)
    joints = info.metadata["actuated_joints"]
    if names != joints:
        missing = [j for j in joints if j not in names]
        if missing:
            raise InputError(f"{where} [model] joints: the URDF has no actuated joint '{missing[0]}' (its joints: {', '.join(names)})")
        raise InputError(f"{where} [model] joints must be in the model's order: {', '.join(names)}")
    frames = set(model.all_frame_names())
    need = [("[feet] left", info.metadata["foot_frames"]["left"]), ("[feet] right", info.metadata["foot_frames"]["right"]),
            ("[model] base_frame", info.metadata["base_frame"]), ("[model] imu_frame", info.metadata["imu_frame"])]
    if "led_positions" not in info.metadata:
        need += [("[model] leds", f) for f in info.metadata["torso_leds"]]
    for key, frame in need:
        if frame not in frames:
            raise InputError(f"{where} {key}: the URDF has no frame '{frame}'")
    import xml.etree.ElementTree as ET

    urdf = ET.parse(info.urdf).getroot()
    children = {j.find("child").get("link") for j in urdf.iter("joint") if j.find("child") is not None}
    roots = [l.get("name") for l in urdf.findall("link") if l.get("name") not in children]
    if info.metadata["base_frame"] not in roots:
        raise InputError(f"{where} [model] base_frame '{info.metadata['base_frame']}' must be the URDF's root link "
                         f"({', '.join(roots) or 'none'}): the floating base")
