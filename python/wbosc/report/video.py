"""Video from a run's log: MuJoCo's offscreen renderer (EGL or OSMesa), a tracking camera,
footstep markers, MP4 through imageio-ffmpeg. Rendering is slow on software GL (about 0.1 s a
frame): the video covers at most `max_seconds` at `fps`."""
from __future__ import annotations

import os
import pathlib


def render(world_xml: str, log: dict, path: pathlib.Path, fps: int = 25, max_seconds: float = 10.0,
           width: int = 640, height: int = 480, quiet: bool = True) -> pathlib.Path | None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import imageio_ffmpeg
    import mujoco
    import numpy as np

    m = mujoco.MjModel.from_xml_string(world_xml)
    d = mujoco.MjData(m)
    t = log["time"][:, 0]
    qpos = log["qpos"]
    frames_t = np.arange(t[0], min(t[-1], t[0] + max_seconds), 1.0 / fps)
    idx = np.searchsorted(t, frames_t).clip(0, len(t) - 1)
    try:
        renderer = mujoco.Renderer(m, height, width)
    except Exception as e:  # no GL on this machine: say so, write no video
        print(f"wbosc: video skipped ({e})")
        return None
    # the robot's base: the body of its free joint (or of the planarizer's pitch hinge)
    joints = [m.joint(i).name for i in range(m.njnt)]
    torso = int(m.jnt_bodyid[m.joint("base" if "base" in joints else "planar_pitch").id])
    # framed for the robot's size: Hume's 2.6 m and 0.6 m for its 0.84 m start height, scaled
    d.qpos[:] = qpos[idx[0]]
    mujoco.mj_forward(m, d)
    size = float(np.clip(d.xpos[torso][2] / 0.84, 0.1, 10.0))
    cam = mujoco.MjvCamera()
    cam.distance, cam.elevation, cam.azimuth = 2.6 * size, -15.0, 135.0
    touchdowns = np.unique(log["robot_touchdown_time"][log["robot_touchdown_time"] > 0]) if "robot_touchdown_time" in log else []
    feet = log.get("foot_position")
    # ffmpeg quiet: its failure (a full disk) is found below and reported in one line, not its own
    writer = imageio_ffmpeg.write_frames(str(path), (width, height), fps=fps, quality=6, macro_block_size=16,
                                         ffmpeg_log_level="quiet")
    writer.send(None)
    for k in idx:
        d.qpos[:] = qpos[k]
        mujoco.mj_forward(m, d)
        cam.lookat[:] = d.xpos[torso] * [1, 1, 0] + [0, 0, 0.6 * size]
        renderer.update_scene(d, camera=cam)
        scn = renderer.scene
        if feet is not None:  # footstep markers at every touchdown so far
            for ttd in touchdowns:
                if ttd > t[k] or scn.ngeom >= scn.maxgeom - 2:
                    continue
                j = np.searchsorted(t, ttd).clip(0, len(t) - 1)
                for f in (feet[j, 0:3], feet[j, 3:6]):
                    g = scn.geoms[scn.ngeom]
                    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([0.03, 0.002, 0.0]),
                                        np.array([f[0], f[1], 0.002]), np.eye(3).ravel(),
                                        np.array([0.1, 0.8, 0.2, 0.8], dtype=np.float32))
                    scn.ngeom += 1
        writer.send(renderer.render().tobytes())
    writer.close()
    renderer.close()
    if not complete_mp4(path):  # ffmpeg could not finish the file (imageio-ffmpeg does not say so)
        import errno
        import shutil

        full = shutil.disk_usage(pathlib.Path(path).parent).free < 8 << 20
        code = errno.ENOSPC if full else errno.EIO
        raise OSError(code, os.strerror(code) if full else "the video encoder (ffmpeg) could not finish the file",
                      str(path))
    return path


def complete_mp4(path) -> bool:
    """True if the file is a whole MP4: top-level boxes that end exactly at the end of the file,
    one of them the index ('moov', written last by ffmpeg)."""
    import struct

    try:
        with open(path, "rb") as f:
            size, pos, boxes = os.fstat(f.fileno()).st_size, 0, set()
            while pos < size:
                f.seek(pos)
                head = f.read(16)
                if len(head) < 8:
                    return False
                n, kind = struct.unpack(">I4s", head[:8])
                if n == 1:
                    n = struct.unpack(">Q", head[8:16])[0] if len(head) == 16 else 0
                elif n == 0:
                    n = size - pos
                if n < 8:
                    return False
                boxes.add(kind)
                pos += n
            return pos == size and b"moov" in boxes
    except OSError:
        return False
