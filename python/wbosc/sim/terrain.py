"""The world's terrain: one description ([terrain] in the world configuration) gives both the
MuJoCo geometry the robot walks on and the height map it perceives.

Terrains (``terrain.type``):

- ``flat``: the floor plane at z = 0.
- ``wedges``: two panels tilted toward each other (the internal-force experiment, Fig. 9).
- ``platform``: a box of ``platform_height`` over x in [platform_start, platform_start + platform_length].
- ``stairs``: ``stair_count`` steps of ``stair_rise`` up (treads ``stair_tread`` long) from
  ``stair_start``, a landing ``stair_landing`` long, and as many steps down.
- ``slope``: a ramp of ``slope_deg`` from ``slope_start`` over ``slope_length`` (along x), then a
  level top (two boxes).
- ``rough``: random ground, a MuJoCo height field: smooth noise (correlation length
  ``rough_correlation``) scaled to ±``rough_amplitude``, from x = ``rough_start`` over
  ``rough_length`` (faded in and out over 0.1 m), drawn from ``rough_seed`` (-1: the run's seed).
- ``slippery``: a mat ``patch_thickness`` thick with friction ``patch_friction`` over x in
  [patch_start, patch_start + patch_length].

The height map (:func:`height_map`) samples the same geometry on a grid of ``map_resolution``
over ``map_extent`` = [x_min, x_max, y_min, y_max]; the robot gets it with ``map_offset`` added
and per-point Gaussian noise of ``map_noise`` (a perception error; seeded by the run's seed).
"""
from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET

import numpy as np

from ..errors import InputError

TERRAINS = ("flat", "wedges", "platform", "stairs", "slope", "rough", "slippery")
# m: the rough ground's height-field grid. MuJoCo's height fields are meant for features large
# against the geoms on them: with 2 and 4 cm cells the 1 cm foot spheres got several contacts per
# prism and spurious kN forces (the ideal world fell on a flat field); 5 cm cells gave clean ones.
HFIELD_RESOLUTION = 0.05
NOISE_STREAM = 0x7E77A1  # the map noise's own stream (never shares draws with the sensors)


def _f(x) -> str:
    return repr(float(x))


def validate(t: dict) -> None:
    """Impossible terrain parameters: one InputError naming the key."""
    if t["type"] not in TERRAINS:
        raise InputError(f"terrain.type '{t['type']}' is unknown (known: {', '.join(TERRAINS)})")
    if not 0 < t["wedge_angle_deg"] < 80:
        raise InputError("terrain.wedge_angle_deg must be in (0, 80)")
    positive = ("platform_length", "stair_tread", "stair_landing", "slope_length", "rough_length",
                "rough_correlation", "patch_length", "patch_thickness", "patch_friction", "map_resolution")
    for key in positive:
        if not t[key] > 0:
            raise InputError(f"terrain.{key} must be positive, got {t[key]}")
    for key in ("platform_height", "stair_rise", "rough_amplitude", "map_noise"):
        if not t[key] >= 0:
            raise InputError(f"terrain.{key} must be >= 0, got {t[key]}")
    if not (isinstance(t["stair_count"], int) and 1 <= t["stair_count"] <= 20):
        raise InputError(f"terrain.stair_count must be an integer in [1, 20], got {t['stair_count']}")
    if not 0 < t["slope_deg"] < 30:
        raise InputError(f"terrain.slope_deg must be in (0, 30), got {t['slope_deg']}")
    if not (isinstance(t["rough_seed"], int) and t["rough_seed"] >= -1):
        raise InputError(f"terrain.rough_seed must be an integer >= -1 (-1: the run's seed), got {t['rough_seed']}")
    ext = t["map_extent"]
    if not (len(ext) == 4 and ext[0] < ext[1] and ext[2] < ext[3]):
        raise InputError(f"terrain.map_extent must be [x_min, x_max, y_min, y_max] with min < max, got {ext}")
    n = ((ext[1] - ext[0]) / t["map_resolution"] + 1) * ((ext[3] - ext[2]) / t["map_resolution"] + 1)
    if n > 4e6:
        raise InputError(f"terrain.map_resolution {t['map_resolution']} m over map_extent {ext} is {n:.3g} grid points "
                         "(at most 4e6)")
    if t["type"] == "rough" and not t["rough_amplitude"] <= 0.2:
        raise InputError(f"terrain.rough_amplitude must be at most 0.2 m, got {t['rough_amplitude']}")


# ---------------------------------------------------------------- geometry as a height function
def _stairs_levels(t: dict) -> list[tuple[float, float, float]]:
    """(x_from, x_to, height) of each stair segment above the floor."""
    n, rise, tread, x = t["stair_count"], t["stair_rise"], t["stair_tread"], t["stair_start"]
    out = []
    for k in range(1, n):
        out.append((x, x + tread, k * rise))
        x += tread
    out.append((x, x + t["stair_landing"], n * rise))
    x += t["stair_landing"]
    for k in range(n - 1, 0, -1):
        out.append((x, x + tread, k * rise))
        x += tread
    return out


def crossing_end(t: dict) -> float | None:
    """x of the far end of the terrain feature (the walking experiments cross it), or None."""
    kind = t["type"]
    if kind == "platform":
        return t["platform_start"] + t["platform_length"]
    if kind == "stairs":
        return _stairs_levels(t)[-1][1]
    if kind == "slope":
        return t["slope_start"] + t["slope_length"]
    if kind == "rough":
        return t["rough_start"] + t["rough_length"]
    if kind == "slippery":
        return t["patch_start"] + t["patch_length"]
    return None


def slope_top_end(t: dict) -> float:
    """x where the slope's level top ends (the map's far edge, at least 0.5 m past the ramp)."""
    return max(t["map_extent"][1], t["slope_start"] + t["slope_length"] + 0.5)


# m (along x, sideways): how far the robot is taken to reach around its start and its goal's path
# (a step lands within max_foot_separation = 0.8 m of the stance foot, the CoM trails a moving goal
# by about 0.45 m; sideways the feet stay within 0.4 m of the CoM's path)
REACH_MARGIN = (1.0, 0.5)
UNPERCEIVED_TOLERANCE = 0.002  # m: a height difference the robot's swing clearance absorbs


def reach_box(start_xy, goal_xy, goal_x_end: float | None = None, margin=REACH_MARGIN):
    """[x_min, x_max, y_min, y_max] the robot can reach: the box around its start, its goal and,
    for a moving goal, the goal's path to goal_x_end, grown by `margin` (along x, sideways)."""
    xs = [start_xy[0], goal_xy[0]] + ([goal_x_end] if goal_x_end is not None else [])
    ys = [start_xy[1], goal_xy[1]]
    return [min(xs) - margin[0], max(xs) + margin[0], min(ys) - margin[1], max(ys) + margin[1]]


def unperceived(t: dict, box, seed: int = 0, step: float = 0.02):
    """Where the terrain within `box` lies outside map_extent and differs from what the robot
    perceives there (the map answers with its edge values outside it): None if nowhere, else
    (x, y, true height, perceived height) of the point of largest difference."""
    ext = t["map_extent"]
    xs = np.arange(box[0], box[1] + 0.5 * step, step)
    ys = np.arange(box[2], box[3] + 0.5 * step, step)
    x, y = np.meshgrid(xs, ys)
    outside = outside_map(t, x, y)
    if not outside.any():
        return None
    x, y = x[outside], y[outside]
    true = height(t, x, y, seed)
    seen = height(t, np.clip(x, ext[0], ext[1]), np.clip(y, ext[2], ext[3]), seed)
    diff = np.abs(true - seen)
    k = int(np.argmax(diff))
    if diff[k] <= UNPERCEIVED_TOLERANCE:
        return None
    return float(x[k]), float(y[k]), float(true[k]), float(seen[k])


def outside_map(t: dict, x, y):
    """True where (x, y) lies outside map_extent (arrays broadcast)."""
    ext, eps = t["map_extent"], 1e-9  # a point on the edge (up to rounding) is on the map
    x, y = np.asarray(x, float), np.asarray(y, float)
    return (x < ext[0] - eps) | (x > ext[1] + eps) | (y < ext[2] - eps) | (y > ext[3] + eps)


def check_level_start(t: dict, feet_xy, who: str, seed: int = 0, radius: float = 0.05,
                      tolerance: float = 0.001) -> None:
    """InputError unless the ground within `radius` of each start foot point (x, y) is level at
    z = 0: the level-start experiments (`who`) put the feet on the floor there."""
    d = np.linspace(-radius, radius, 11)
    for fx, fy in feet_xy:
        x, y = np.meshgrid(fx + d, fy + d)
        z = height(t, x, y, seed)
        k = int(np.argmax(np.abs(z)))
        if abs(z.flat[k]) > tolerance:
            raise InputError(f"the {who} experiment starts with its feet on level ground at z = 0, but terrain "
                             f"'{t['type']}' is {z.flat[k]:+.3f} m high at (x, y) = ({x.flat[k]:.2f}, {y.flat[k]:.2f}) "
                             f"beside a start foot: move the terrain (e.g. terrain.platform_start) or choose another "
                             "terrain.type")


def _rough_grid(t: dict, seed: int):
    """(x0, y0, grid) of the rough height field at HFIELD_RESOLUTION over the map extent (drawn
    once per ground: the world's geoms and the robot's map both ask for it)."""
    keys = ("map_extent", "rough_correlation", "rough_amplitude", "rough_start", "rough_length")
    return _rough_grid_of(tuple(t["map_extent"]), *(t[k] for k in keys[1:]),
                          t["rough_seed"] if t["rough_seed"] >= 0 else seed)


@functools.lru_cache(maxsize=4)
def _rough_grid_of(ext, correlation, amplitude, start, length, seed):
    res = HFIELD_RESOLUTION
    xs = np.arange(ext[0], ext[1] + 0.5 * res, res)
    ys = np.arange(ext[2], ext[3] + 0.5 * res, res)
    rng = np.random.default_rng([seed, 0x2060])
    white = rng.standard_normal((len(ys), len(xs)))
    # smooth noise: a Gaussian filter of the correlation length, separable, by FFT (periodic, then cropped)
    sigma = correlation / res
    fy = np.fft.fftfreq(len(ys))[:, None]
    fx = np.fft.fftfreq(len(xs))[None, :]
    smooth = np.real(np.fft.ifft2(np.fft.fft2(white) * np.exp(-2 * (math.pi * sigma) ** 2 * (fx ** 2 + fy ** 2))))
    smooth *= amplitude / max(np.abs(smooth).max(), 1e-12)
    fade = np.clip(np.minimum(xs - start, start + length - xs) / 0.1, 0.0, 1.0)
    grid = smooth * fade[None, :]
    grid.setflags(write=False)  # shared by the cache
    return xs[0], ys[0], grid


def height(t: dict, x, y, seed: int = 0):
    """Ground height (m) of the terrain at (x, y) (arrays broadcast); the top of the wedges' panels."""
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    kind = t["type"]
    z = np.zeros(x.shape)
    if kind == "platform":
        a = t["platform_start"]
        z[(x >= a) & (x <= a + t["platform_length"]) & (np.abs(y) <= 1.0)] = t["platform_height"]
    elif kind == "stairs":
        for a, b, h in _stairs_levels(t):
            z[(x >= a) & (x < b) & (np.abs(y) <= 1.0)] = h
    elif kind == "slope":
        a, L, g = t["slope_start"], t["slope_length"], math.tan(math.radians(t["slope_deg"]))
        # the ramp and its level top are 2 m wide boxes; the top ends at slope_top_end (the floor after)
        z = np.where((np.abs(y) <= 1.0) & (x <= slope_top_end(t)), g * np.clip(x - a, 0.0, L), 0.0)
    elif kind == "rough":
        x0, y0, grid = _rough_grid(t, seed)
        z = _bilinear(x0, y0, HFIELD_RESOLUTION, grid, x, y)
        ext = t["map_extent"]  # the height field covers the map extent; the floor lies 0.5 m below elsewhere
        z = np.where((x >= ext[0]) & (x <= ext[1]) & (y >= ext[2]) & (y <= ext[3]), z, -0.5)
    elif kind == "slippery":
        a = t["patch_start"]
        z[(x >= a) & (x <= a + t["patch_length"]) & (np.abs(y) <= 1.0)] = t["patch_thickness"]
    elif kind == "wedges":
        # each panel's top surface: z = (|x| - gap/2) tan(angle) over its length
        ang = math.radians(t["wedge_angle_deg"])
        r = np.abs(x) - t["wedge_gap"] / 2
        z = np.where((r >= 0) & (r <= 1.2 * math.cos(ang)) & (np.abs(y) <= 0.5), r * math.tan(ang), -0.5)
    return z


def _bilinear(x0, y0, res, grid, x, y):
    ny, nx = grid.shape
    fx = np.clip((x - x0) / res, 0, nx - 1)
    fy = np.clip((y - y0) / res, 0, ny - 1)
    ix = np.minimum(fx.astype(int), nx - 2)
    iy = np.minimum(fy.astype(int), ny - 2)
    u, v = fx - ix, fy - iy
    return ((1 - v) * ((1 - u) * grid[iy, ix] + u * grid[iy, ix + 1])
            + v * ((1 - u) * grid[iy + 1, ix] + u * grid[iy + 1, ix + 1]))


def height_map(t: dict, seed: int = 0, perceived: bool = True):
    """(x0, y0, resolution, grid[ny, nx]) of the terrain; `perceived`: with map_offset and map_noise."""
    ext, res = t["map_extent"], t["map_resolution"]
    xs = ext[0] + res * np.arange(int(round((ext[1] - ext[0]) / res)) + 1)
    ys = ext[2] + res * np.arange(int(round((ext[3] - ext[2]) / res)) + 1)
    grid = height(t, xs[None, :], ys[:, None], seed)
    if perceived:
        grid = grid + t["map_offset"]
        if t["map_noise"] > 0:
            grid = grid + np.random.default_rng([seed, NOISE_STREAM]).normal(0.0, t["map_noise"], grid.shape)
    return float(xs[0]), float(ys[0]), float(res), np.ascontiguousarray(grid)


# ---------------------------------------------------------------- geometry as MuJoCo geoms
def add_geoms(root: ET.Element, t: dict, mu: float, seed: int, foot_geoms) -> None:
    """Add the terrain's geoms to the MJCF `root` (the floor plane exists; its friction is set).
    A contact's friction is the terrain's: MuJoCo takes the larger of the two geoms' coefficients,
    so the feet's are set to zero (with the feet's 1.0 of the robot model, a terrain friction
    below 1 did nothing). Geom priority would do it too, but would also replace the feet's
    contact stiffness (solref) with the terrain's."""
    world = root.find("worldbody")
    floor = world.find("geom[@name='floor']")
    friction = f"{_f(mu)} 0.005 0.0001"
    floor.set("friction", friction)
    for geom in root.iter("geom"):
        if geom.get("name", "") in foot_geoms:
            geom.set("friction", "0 0 0")
    common = dict(friction=friction, contype="1", conaffinity="1")
    kind = t["type"]
    if kind == "wedges":
        angle = math.radians(t["wedge_angle_deg"])
        gap = t["wedge_gap"]
        half = 0.6
        floor.set("pos", "0 0 -0.5")  # ground far below: the robot stands on the panels
        for sign, name in ((1.0, "wedge_front"), (-1.0, "wedge_rear")):
            # the front panel rises toward +x (normal leans back toward the robot), the rear mirrors it
            cx = sign * (gap / 2 + half * math.cos(angle))
            cz = half * math.sin(angle)
            ET.SubElement(world, "geom", name=name, type="box", size=f"{_f(half)} 0.5 0.01",
                          pos=f"{_f(cx)} 0 {_f(cz - 0.01 / math.cos(angle))}", euler=f"0 {_f(-sign * angle)} 0",
                          rgba="0.6 0.5 0.4 1", **common)
    elif kind == "platform":
        h, x0, length = t["platform_height"], t["platform_start"], t["platform_length"]
        if h > 0:
            ET.SubElement(world, "geom", name="platform", type="box", size=f"{_f(length / 2)} 1.0 {_f(h / 2)}",
                          pos=f"{_f(x0 + length / 2)} 0 {_f(h / 2)}", rgba="0.5 0.5 0.55 1", **common)
    elif kind == "stairs":
        for k, (a, b, h) in enumerate(_stairs_levels(t)):
            if h > 0:
                ET.SubElement(world, "geom", name=f"stair_{k}", type="box", size=f"{_f((b - a) / 2)} 1.0 {_f(h / 2)}",
                              pos=f"{_f((a + b) / 2)} 0 {_f(h / 2)}", rgba="0.5 0.5 0.55 1", **common)
    elif kind == "slippery":
        a, L, th = t["patch_start"], t["patch_length"], t["patch_thickness"]
        pf = f"{_f(t['patch_friction'])} 0.005 0.0001"
        ET.SubElement(world, "geom", name="slippery_patch", type="box", size=f"{_f(L / 2)} 1.0 {_f(th / 2)}",
                      pos=f"{_f(a + L / 2)} 0 {_f(th / 2)}", rgba="0.3 0.5 0.8 1",
                      **dict(common, friction=pf))
    elif kind == "slope":
        # a tilted box whose top face rises from (slope_start, 0) at slope_deg, and a level box on
        # top (plane contacts, exact: a height field's prisms gave the point feet spurious contacts)
        a, L, ang = t["slope_start"], t["slope_length"], math.radians(t["slope_deg"])
        top, th = math.tan(ang) * L, 0.05
        nx, nz = -math.sin(ang), math.cos(ang)  # the top face's normal
        cx, cz = a + L / 2 - nx * th / 2, top / 2 - nz * th / 2
        ET.SubElement(world, "geom", name="slope", type="box", size=f"{_f(L / (2 * math.cos(ang)))} 1.0 {_f(th / 2)}",
                      pos=f"{_f(cx)} 0 {_f(cz)}", euler=f"0 {_f(-ang)} 0", rgba="0.55 0.5 0.45 1", **common)
        if top > 0:
            end = slope_top_end(t)
            ET.SubElement(world, "geom", name="slope_top", type="box", size=f"{_f((end - a - L) / 2)} 1.0 {_f(top / 2)}",
                          pos=f"{_f((a + L + end) / 2)} 0 {_f(top / 2)}", rgba="0.55 0.5 0.45 1", **common)
    elif kind == "rough":
        # a height field over the map extent replaces the floor there (the plane moves far below,
        # so no point touches both); vertex heights are the height function's at its grid points
        ext, res = t["map_extent"], HFIELD_RESOLUTION
        xs = np.arange(ext[0], ext[1] + 0.5 * res, res)
        ys = np.arange(ext[2], ext[3] + 0.5 * res, res)
        grid = height(t, xs[None, :], ys[:, None], seed)
        lo, hi = float(grid.min()), float(grid.max())
        span = max(hi - lo, 1e-6)
        asset = root.find("asset")
        if asset is None:
            asset = ET.SubElement(root, "asset")
        # MuJoCo lists the elevation rows from +y down to -y
        data = " ".join(f"{v:.6g}" for v in ((grid[::-1] - lo) / span).ravel())
        ET.SubElement(asset, "hfield", name="terrain", nrow=str(len(ys)), ncol=str(len(xs)),
                      size=f"{_f((xs[-1] - xs[0]) / 2)} {_f((ys[-1] - ys[0]) / 2)} {_f(span)} 0.1", elevation=data)
        ET.SubElement(world, "geom", name="terrain", type="hfield", hfield="terrain",
                      pos=f"{_f((xs[0] + xs[-1]) / 2)} {_f((ys[0] + ys[-1]) / 2)} {_f(lo)}", rgba="0.55 0.5 0.45 1",
                      **common)
        floor.set("pos", "0 0 -0.5")
